#include "server/shape_index.hpp"

#include <mutex>

namespace srd::server {

EntryPtr ShapeIndex::make_entry(v1::ShapeSummary summary, ShapeFeatures features) const {
  auto entry = std::make_shared<IndexEntry>();
  entry->compatible = features.parameters == parameters_;
  if (entry->compatible) entry->descriptor = retrieval_vector(features);
  summary.set_parameters_match(entry->compatible);
  entry->summary = std::move(summary);
  entry->features = std::move(features);
  return entry;
}

EntryPtr ShapeIndex::find(const std::string& id) const {
  std::shared_lock lock(mutex_);
  auto it = entries_.find(id);
  return it == entries_.end() ? nullptr : it->second;
}

void ShapeIndex::put(EntryPtr entry) {
  std::string id = entry->summary.id();
  std::unique_lock lock(mutex_);
  entries_[std::move(id)] = std::move(entry);
}

void ShapeIndex::erase(const std::string& id) {
  std::unique_lock lock(mutex_);
  entries_.erase(id);
}

int64_t ShapeIndex::size() const {
  std::shared_lock lock(mutex_);
  return static_cast<int64_t>(entries_.size());
}

void ShapeIndex::page(const std::string& after, int size, v1::ListResponse& out) const {
  std::shared_lock lock(mutex_);
  auto it = after.empty() ? entries_.begin() : entries_.upper_bound(after);
  for (; it != entries_.end() && out.shapes_size() < size; ++it) *out.add_shapes() = it->second->summary;
  if (it != entries_.end() && out.shapes_size() > 0) out.set_next_page_token(out.shapes(out.shapes_size() - 1).id());
  out.set_total(static_cast<int64_t>(entries_.size()));
}

std::vector<EntryPtr> ShapeIndex::entries() const {
  std::shared_lock lock(mutex_);
  std::vector<EntryPtr> out;
  out.reserve(entries_.size());
  for (const auto& [id, entry] : entries_) out.push_back(entry);
  return out;
}

}  // namespace srd::server
