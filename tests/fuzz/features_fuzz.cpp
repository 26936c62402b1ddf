// libFuzzer target: stored-record decoding. The bytes are a v1::ShapeRecord (what the server
// reads back from RocksDB); its features go through from_proto (server/convert.hpp) and, when
// they decode, into a match against a valid shape computed once at start-up, both ways round.
// from_proto must refuse inconsistent records with srd::Error: a crash, a sanitizer report, an
// exception of another type or an unbounded allocation here is a bug in the conversion.
// The first byte chooses the match options (method, chirality, tuple set, metric).

#include <cstddef>
#include <cstdint>
#include <cstdio>

#include "core/error.hpp"
#include "core/features.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/shapes.hpp"
#include "server/convert.hpp"
#include "srd/v1/srd.pb.h"
#include "tests/fuzz/fuzz_options.hpp"

namespace {

// A humanoid of 906 vertices (subdivision level 1) with fuzz::feature_options(), as the seed
// records of fuzz_seeds.
const srd::ShapeFeatures& valid_shape() {
  static const srd::ShapeFeatures* features = [] {
    const srd::FeatureOptions options = srd::fuzz::feature_options();
    const srd::Humanoid h = srd::humanoid({.subdivisions = 1, .pose = {}, .left_arm_scale = 1.3});
    return new srd::ShapeFeatures(srd::compute_features(srd::prepare_mesh(h.mesh), options));
  }();
  return *features;
}

srd::MatchOptions options_from(uint8_t byte) {
  srd::MatchOptions o;
  constexpr srd::MatchMethod kMethods[] = {srd::MatchMethod::kPaper, srd::MatchMethod::kExhaustive,
                                           srd::MatchMethod::kPartial};
  constexpr srd::Chirality kChiralities[] = {srd::Chirality::kSame, srd::Chirality::kMirror,
                                             srd::Chirality::kAny};
  o.method = kMethods[byte % 3];
  o.chirality = kChiralities[(byte / 3) % 3];
  o.tuples = (byte / 9) % 2 ? srd::TupleSet::kAll : srd::TupleSet::kCyclic;
  o.metric = (byte / 18) % 2 ? srd::SrdMetric::kL1 : srd::SrdMetric::kChiSquared;
  o.orient_embedding = (byte / 36) % 2 == 0;
  return o;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  valid_shape();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  srd::v1::ShapeRecord record;
  if (!record.ParseFromArray(data + 1, static_cast<int>(size - 1))) return 0;
  srd::ShapeFeatures features;
  try {
    features = srd::server::from_proto(record.features());
  } catch (const srd::Error&) {
    return 0;
  }
  const srd::Matcher matcher(options_from(data[0]));
  for (int way = 0; way < 2; ++way) {
    try {
      way == 0 ? matcher.match(features, valid_shape()) : matcher.match(valid_shape(), features);
    } catch (const srd::Error&) {
    }
  }
  return 0;
}
