#include "core/enum_names.hpp"

namespace srd {

MatchMethod parse_match_method(const std::string& name) {
  return parse_enum(kMatchMethodNames, name, "match method");
}
const char* match_method_name(MatchMethod method) { return enum_name(kMatchMethodNames, method); }

Chirality parse_chirality(const std::string& name) { return parse_enum(kChiralityNames, name, "chirality"); }
const char* chirality_name(Chirality chirality) { return enum_name(kChiralityNames, chirality); }

TupleSet parse_tuple_set(const std::string& name) { return parse_enum(kTupleSetNames, name, "tuple set"); }
const char* tuple_set_name(TupleSet set) { return enum_name(kTupleSetNames, set); }

SrdMetric parse_srd_metric(std::string_view name) { return parse_enum(kSrdMetricNames, name, "SRD metric"); }
const char* srd_metric_name(SrdMetric metric) { return enum_name(kSrdMetricNames, metric); }

bool parse_binning(std::string_view name) { return parse_enum(kBinningNames, name, "binning"); }
const char* binning_name(bool soft_bins) { return enum_name(kBinningNames, soft_bins); }

}  // namespace srd
