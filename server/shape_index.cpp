#include "server/shape_index.hpp"

#include <algorithm>
#include <mutex>

#include "core/error.hpp"
#include "server/convert.hpp"

namespace srd::server {
namespace {

using Candidate = std::pair<EntryPtr, double>;

bool nearer(const Candidate& a, const Candidate& b) {
  return a.second != b.second ? a.second < b.second : a.first->summary.id() < b.first->summary.id();
}

// The first `count` of `all` in (distance, id) order, sorted.
void keep_nearest(std::vector<Candidate>& all, int count) {
  const auto n = std::min<size_t>(all.size(), static_cast<size_t>(std::max(count, 0)));
  std::partial_sort(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(n), all.end(), nearer);
  all.resize(n);
}

}  // namespace

ShapeIndex::ShapeIndex(const FeatureParameters& parameters, const IndexOptions& options)
    : parameters_(parameters), options_(options) {
  if (options.ann_threshold < 0 || options.ann_oversample < 1)
    throw invalid_argument("index: ann_threshold must not be negative and ann_oversample at least 1");
}

ShapeIndex::~ShapeIndex() = default;

EntryPtr ShapeIndex::make_entry(const v1::IndexRecord& record) const {
  auto entry = std::make_shared<IndexEntry>();
  entry->compatible = from_proto(record.parameters()) == parameters_;
  entry->descriptor = retrieval_vector_of(record);
  entry->summary = record.summary();
  entry->summary.set_parameters_match(entry->compatible);
  return entry;
}

EntryPtr ShapeIndex::find(const std::string& id) const {
  std::shared_lock lock(mutex_);
  auto it = entries_.find(id);
  return it == entries_.end() ? nullptr : it->second.entry;
}

void ShapeIndex::put_locked(EntryPtr entry) {
  const std::string& id = entry->summary.id();
  auto it = entries_.find(id);
  if (it == entries_.end()) {
    uint32_t slot;
    if (!free_slots_.empty()) {
      slot = free_slots_.back();
      free_slots_.pop_back();
    } else {
      slot = static_cast<uint32_t>(slots_.size());
      slots_.emplace_back();
    }
    it = entries_.emplace(id, Stored{nullptr, slot}).first;
  } else if (it->second.entry->compatible) {
    --compatible_;
  }
  const uint32_t slot = it->second.slot;
  if (entry->compatible) ++compatible_;
  if (ann_) {  // a replaced vector, or an incompatible shape leaving the graph
    if (entry->compatible)
      ann_->put(slot, entry->descriptor.data());
    else
      ann_->erase(slot);
  }
  slots_[slot] = entry;
  it->second.entry = std::move(entry);
}

void ShapeIndex::put(EntryPtr entry) {
  std::unique_lock lock(mutex_);
  put_locked(std::move(entry));
  if (!ann_ && compatible_ >= options_.ann_threshold) build_ann_locked();
}

void ShapeIndex::put_all(std::vector<EntryPtr> entries) {
  std::unique_lock lock(mutex_);
  for (EntryPtr& e : entries) put_locked(std::move(e));
  if (!ann_ && compatible_ >= options_.ann_threshold) build_ann_locked();
}

void ShapeIndex::build_ann_locked() {
  ann_ = std::make_unique<AnnIndex>(prefilter_dimensions(parameters_), options_.ann,
                                    static_cast<int64_t>(slots_.size()) + 1024);
  std::vector<uint32_t> labels;
  std::vector<std::vector<float>> vectors;
  for (const auto& [id, stored] : entries_)
    if (stored.entry->compatible) {
      labels.push_back(stored.slot);
      vectors.push_back(stored.entry->descriptor);
    }
  std::vector<const float*> pointers;
  for (const auto& v : vectors) pointers.push_back(v.data());
  ann_->build(labels, pointers);
}

void ShapeIndex::erase(const std::string& id) {
  std::unique_lock lock(mutex_);
  auto it = entries_.find(id);
  if (it == entries_.end()) return;
  const uint32_t slot = it->second.slot;
  if (it->second.entry->compatible) --compatible_;
  if (ann_) ann_->erase(slot);
  slots_[slot] = nullptr;
  free_slots_.push_back(slot);
  entries_.erase(it);
}

int64_t ShapeIndex::size() const {
  std::shared_lock lock(mutex_);
  return static_cast<int64_t>(entries_.size());
}

void ShapeIndex::page(const std::string& after, int size, v1::ListResponse& out) const {
  std::shared_lock lock(mutex_);
  auto it = after.empty() ? entries_.begin() : entries_.upper_bound(after);
  for (; it != entries_.end() && out.shapes_size() < size; ++it) *out.add_shapes() = it->second.entry->summary;
  if (it != entries_.end() && out.shapes_size() > 0) out.set_next_page_token(out.shapes(out.shapes_size() - 1).id());
  out.set_total(static_cast<int64_t>(entries_.size()));
}

bool ShapeIndex::ann_active() const {
  std::shared_lock lock(mutex_);
  return ann_ != nullptr;
}

int64_t ShapeIndex::ann_memory_bytes() const {
  std::shared_lock lock(mutex_);
  return ann_ ? ann_->memory_bytes() : 0;
}

ShapeIndex::Prefiltered ShapeIndex::prefilter(const std::vector<float>& query, const std::string& exclude_id, int count,
                                              bool exact) const {
  std::shared_lock lock(mutex_);
  Prefiltered out;
  out.considered = static_cast<int>(compatible_);
  out.incompatible = static_cast<int>(static_cast<int64_t>(entries_.size()) - compatible_);
  if (auto self = entries_.find(exclude_id); !exclude_id.empty() && self != entries_.end())
    --(self->second.entry->compatible ? out.considered : out.incompatible);

  std::vector<Candidate>& c = out.candidates;
  if (exact || !ann_ || compatible_ < options_.ann_threshold) {
    c.reserve(static_cast<size_t>(out.considered));
    for (const auto& [id, stored] : entries_)
      if (stored.entry->compatible && id != exclude_id)
        c.emplace_back(stored.entry, retrieval_distance(query, stored.entry->descriptor));
    keep_nearest(c, count > 0 ? count : out.considered);
    return out;
  }
  // The graph's candidates, then their exact distances.
  out.approximate = true;
  const int ask = std::max(options_.ann_oversample * count, count + 64) + 1;  // + 1: the query itself
  std::vector<uint32_t> labels;
  for (const auto& [distance, label] : ann_->search(query.data(), ask)) labels.push_back(label);
  for (uint32_t label : labels) {
    const EntryPtr& e = slots_[label];
    if (e && e->compatible && e->summary.id() != exclude_id)
      c.emplace_back(e, retrieval_distance(query, e->descriptor));
  }
  keep_nearest(c, count);
  return out;
}

}  // namespace srd::server
