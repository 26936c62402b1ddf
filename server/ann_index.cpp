#include "server/ann_index.hpp"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <string>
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

void AnnIndex::save(const std::string& path) const {
  impl_->graph->saveIndex(path);  // an std::ofstream: the caller checks the file it wrote (digest, size)
}

std::unique_ptr<AnnIndex> AnnIndex::load(const std::string& path, int dimensions, const AnnOptions& options,
                                         int64_t capacity) {
  auto out = std::make_unique<AnnIndex>(dimensions, options, 16);
  using Graph = hnswlib::HierarchicalNSW<float>;
  using hnswlib::tableint;
  std::unique_ptr<Graph> g;
  try {
    g = std::make_unique<Graph>(&out->impl_->space, path, false, static_cast<size_t>(std::max<int64_t>(capacity, 16)));
  } catch (const std::exception& e) {  // hnswlib: "Cannot open file", "Index seems to be corrupted or unsupported"
    throw Error(ErrorKind::kDataLoss, std::string("ann index ") + path + ": " + e.what());
  }
  auto bad = [&](const std::string& what) { return Error(ErrorKind::kDataLoss, "ann index " + path + ": " + what); };
  const size_t data = static_cast<size_t>(dimensions) * sizeof(float);
  if (g->M_ != static_cast<size_t>(options.m) || g->ef_construction_ != static_cast<size_t>(options.ef_construction))
    throw bad("built with M " + std::to_string(g->M_) + " and ef_construction " + std::to_string(g->ef_construction_) +
              ", not " + std::to_string(options.m) + " and " + std::to_string(options.ef_construction));
  if (g->maxM_ != g->M_ || g->maxM0_ != 2 * g->M_ || g->offsetData_ != g->size_links_level0_ ||
      g->size_data_per_element_ != g->size_links_level0_ + data + sizeof(hnswlib::labeltype) ||
      g->label_offset_ != g->size_links_level0_ + data || g->offsetLevel0_ != 0)
    throw bad("its element layout is not that of " + std::to_string(dimensions) + " floats");
  const size_t n = g->cur_element_count;
  if (n > 0 && (g->enterpoint_node_ >= n || g->maxlevel_ < 0 || g->element_levels_[g->enterpoint_node_] != g->maxlevel_))
    throw bad("its entry point is out of range");
  // Every element's links: counts within the level's maximum, neighbours within the elements.
  for (size_t i = 0; i < n; ++i) {
    if (g->element_levels_[i] > g->maxlevel_) throw bad("an element above the top level");
    for (int level = 0; level <= g->element_levels_[i]; ++level) {
      hnswlib::linklistsizeint* list = level == 0 ? g->get_linklist0(static_cast<tableint>(i))
                                                        : g->get_linklist(static_cast<tableint>(i), level);
      const size_t count = g->getListCount(list);
      if (count > (level == 0 ? g->maxM0_ : g->maxM_)) throw bad("an element with too many links");
      const auto* links = reinterpret_cast<const tableint*>(list + 1);
      for (size_t j = 0; j < count; ++j)
        if (links[j] >= n) throw bad("a link out of range");
    }
  }
  g->num_deleted_ = 0;  // loadIndex counts onto a member it does not initialise
  for (size_t i = 0; i < n; ++i)
    if (g->isMarkedDeleted(static_cast<tableint>(i))) {
      ++g->num_deleted_;
      out->impl_->deleted.insert(static_cast<uint32_t>(g->getExternalLabel(static_cast<tableint>(i))));
    }
  if (g->label_lookup_.size() != n) throw bad("two elements with one label");
  g->setEf(options.ef_search);
  out->impl_->graph = std::move(g);
  return out;
}

std::vector<uint32_t> AnnIndex::labels() const {
  std::vector<uint32_t> out;
  for (const auto& [label, internal] : impl_->graph->label_lookup_)
    if (!impl_->graph->isMarkedDeleted(internal)) out.push_back(static_cast<uint32_t>(label));
  std::sort(out.begin(), out.end());
  return out;
}

const float* AnnIndex::vector(uint32_t label) const {
  const auto& g = *impl_->graph;
  auto it = g.label_lookup_.find(label);
  if (it == g.label_lookup_.end() || g.isMarkedDeleted(it->second)) return nullptr;
  return reinterpret_cast<const float*>(g.getDataByInternalId(it->second));
}

int64_t AnnIndex::memory_bytes() const {
  const auto& g = *impl_->graph;
  int64_t bytes = static_cast<int64_t>(g.max_elements_ * g.size_data_per_element_);
  for (size_t i = 0; i < g.cur_element_count; ++i)
    if (g.element_levels_[i] > 0) bytes += static_cast<int64_t>(g.size_links_per_element_ * g.element_levels_[i]);
  return bytes + static_cast<int64_t>(g.max_elements_ * (sizeof(std::mutex) + sizeof(void*) + sizeof(int)));
}

}  // namespace srd::server
