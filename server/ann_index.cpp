#include "server/ann_index.hpp"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <unordered_set>

// hnswlib.h defines non-inline functions: this is the one translation unit that includes it.
// NO_MANUAL_VECTORIZATION: without it hnswlib 0.6.2 (USE_SSE) prefetches, in searchBaseLayer,
// the neighbour one past the end of a full link list, `*(datal + j + 1)` for j = size - 1: a
// 4-byte heap read past the allocation that ASan reports (ShapeIndex.GraphCandidates... under
// .ci/sanitize; upstream nmslib/hnswlib#107 and #578, the fixes #459 and #628 unmerged). The
// macro only turns off hnswlib's SSE/AVX distances, which this index does not use (its L1 is
// l1_distance below), and those prefetch hints.
#define NO_MANUAL_VECTORIZATION
#include <hnswlib/hnswlib.h>
#include <tbb/parallel_for.h>

#include "core/error.hpp"

namespace srd::server {
namespace {

// L1 over `dimensions` floats (hnswlib ships L2 and inner product only).
float l1_distance(const void* a, const void* b, const void* parameter) {
  const auto* x = static_cast<const float*>(a);
  const auto* y = static_cast<const float*>(b);
  const size_t n = *static_cast<const size_t*>(parameter);
  float sum = 0;
  for (size_t i = 0; i < n; ++i) sum += std::abs(x[i] - y[i]);
  return sum;
}

class L1Space : public hnswlib::SpaceInterface<float> {
 public:
  explicit L1Space(size_t dimensions) : dimensions_(dimensions) {}
  size_t get_data_size() override { return dimensions_ * sizeof(float); }
  hnswlib::DISTFUNC<float> get_dist_func() override { return &l1_distance; }
  void* get_dist_func_param() override { return &dimensions_; }

 private:
  size_t dimensions_;
};

}  // namespace

int prefilter_dimensions(const FeatureParameters& p) { return retrieval_vector_size(p); }

struct AnnIndex::Impl {
  L1Space space;
  std::unique_ptr<hnswlib::HierarchicalNSW<float>> graph;
  std::unordered_set<uint32_t> deleted;
  explicit Impl(size_t dimensions) : space(dimensions) {}
};

AnnIndex::AnnIndex(int dimensions, const AnnOptions& options, int64_t capacity)
    : dimensions_(dimensions), options_(options), impl_(std::make_unique<Impl>(static_cast<size_t>(dimensions))) {
  if (dimensions <= 0 || options.m < 2 || options.ef_construction < 1 || options.ef_search < 1)
    throw invalid_argument("ann index: dimensions, m, ef_construction and ef_search must be positive");
  impl_->graph = std::make_unique<hnswlib::HierarchicalNSW<float>>(
      &impl_->space, static_cast<size_t>(std::max<int64_t>(capacity, 16)), options.m, options.ef_construction);
  impl_->graph->setEf(options.ef_search);
}

AnnIndex::~AnnIndex() = default;

void AnnIndex::put(uint32_t label, const float* vector) {
  auto& g = *impl_->graph;
  if (g.cur_element_count >= g.max_elements_) g.resizeIndex(std::max<size_t>(2 * g.max_elements_, 1024));
  g.addPoint(vector, label);  // an existing label: its vector replaced, unmarked
  impl_->deleted.erase(label);
}

void AnnIndex::build(const std::vector<uint32_t>& labels, const std::vector<const float*>& vectors) {
  auto& g = *impl_->graph;
  if (labels.size() != vectors.size()) throw Error(ErrorKind::kInternal, "ann index: labels and vectors differ in count");
  if (g.cur_element_count + labels.size() > g.max_elements_) g.resizeIndex(g.cur_element_count + labels.size() + 1024);
  // hnswlib's addPoint is safe concurrently with itself (per-node locks) once the capacity suffices.
  tbb::parallel_for(size_t{0}, labels.size(), [&](size_t i) { g.addPoint(vectors[i], labels[i]); });
}

void AnnIndex::erase(uint32_t label) {
  auto& g = *impl_->graph;
  if (impl_->deleted.count(label) || g.label_lookup_.find(label) == g.label_lookup_.end()) return;
  g.markDelete(label);
  impl_->deleted.insert(label);
}

std::vector<std::pair<float, uint32_t>> AnnIndex::search(const float* query, int count) const {
  std::vector<std::pair<float, uint32_t>> out;
  if (count <= 0 || size() == 0) return out;
  auto found = impl_->graph->searchKnn(query, static_cast<size_t>(count));  // farthest first
  out.resize(found.size());
  for (size_t i = out.size(); i-- > 0; found.pop()) {
    out[i] = {found.top().first, static_cast<uint32_t>(found.top().second)};
  }
  return out;
}

int64_t AnnIndex::size() const {
  return static_cast<int64_t>(impl_->graph->cur_element_count) - static_cast<int64_t>(impl_->deleted.size());
}

int64_t AnnIndex::memory_bytes() const {
  const auto& g = *impl_->graph;
  int64_t bytes = static_cast<int64_t>(g.max_elements_ * g.size_data_per_element_);
  for (size_t i = 0; i < g.cur_element_count; ++i)
    if (g.element_levels_[i] > 0) bytes += static_cast<int64_t>(g.size_links_per_element_ * g.element_levels_[i]);
  return bytes + static_cast<int64_t>(g.max_elements_ * (sizeof(std::mutex) + sizeof(void*) + sizeof(int)));
}

}  // namespace srd::server
