#include "server/shape_index.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <future>
#include <mutex>
#include <unordered_map>

#include "core/error.hpp"
#include "server/convert.hpp"

namespace srd::server {
namespace {

using Candidate = std::pair<EntryPtr, double>;

// A candidate while the prefilter scans: its entry by address, so that only the kept ones copy
// (and count) their shared pointer.
struct Scanned {
  double distance;
  const EntryPtr* entry;
};

struct Nearer {
  bool operator()(const Scanned& a, const Scanned& b) const {
    return a.distance != b.distance ? a.distance < b.distance : (*a.entry)->summary.id() < (*b.entry)->summary.id();
  }
};

// The first `count` of `all` in (distance, id) order, sorted. (partial_sort is a heap sort:
// for all of them, as the exact scan asks, std::sort is about twice as fast; the same order, since
// (distance, id) is a strict total order.)
std::vector<Candidate> keep_nearest(std::vector<Scanned>& all, int count) {
  const auto n = std::min<size_t>(all.size(), static_cast<size_t>(std::max(count, 0)));
  if (n == all.size())
    std::sort(all.begin(), all.end(), Nearer{});
  else
    std::partial_sort(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(n), all.end(), Nearer{});
  std::vector<Candidate> out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) out.emplace_back(*all[i].entry, all[i].distance);
  return out;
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
    ann_dirty_ = true;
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

namespace {
double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
}  // namespace

ShapeIndex::SavedGraph ShapeIndex::read_saved_graph(ShapeStore& store) const {
  const auto start = std::chrono::steady_clock::now();
  SavedGraph out;
  const int dimensions = prefilter_dimensions(parameters_);
  std::optional<v1::AnnGraph> saved = store.saved_ann_graph(out.why);
  if (saved && (saved->dimensions() != dimensions || saved->m() != options_.ann.m ||
                saved->ef_construction() != options_.ann.ef_construction)) {
    out.why = "it was saved with other dimensions or graph options (M, ef_construction)";
    saved.reset();
  }
  if (saved) {
    try {
      out.graph = AnnIndex::load(store.ann_graph_path(), dimensions, options_.ann, saved->label_ids_size() + 1024);
      out.description = std::move(*saved);
    } catch (const Error& e) {
      out.why = e.what();
    }
  }
  out.seconds = seconds_since(start);
  return out;
}

ShapeIndex::LoadReport ShapeIndex::load(std::vector<EntryPtr> entries, ShapeStore& store) {
  return load([&] { return std::move(entries); }, store);
}

ShapeIndex::LoadReport ShapeIndex::load(const std::function<std::vector<EntryPtr>()>& read_entries, ShapeStore& store) {
  {
    std::shared_lock lock(mutex_);
    if (!entries_.empty() || ann_) throw Error(ErrorKind::kInternal, "index: load() into an index that holds entries");
  }
  // The saved graph (digest, file, checks) on another thread while this one reads the records.
  std::future<SavedGraph> pending = std::async(std::launch::async, [&] { return read_saved_graph(store); });
  std::vector<EntryPtr> entries;
  try {
    entries = read_entries();
  } catch (...) {
    pending.wait();
    throw;
  }
  SavedGraph saved = pending.get();
  LoadReport report;
  int64_t compatible = 0;
  for (const EntryPtr& e : entries) compatible += e->compatible;
  if (compatible < options_.ann_threshold) {  // the exact scan serves: no graph
    std::unique_lock lock(mutex_);
    for (EntryPtr& e : entries) put_locked(std::move(e));
    return report;
  }
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<AnnIndex> graph = std::move(saved.graph);
  const std::string why = saved.why;
  const v1::AnnGraph* description = &saved.description;
  std::unique_lock lock(mutex_);
  if (graph) {
    report.reconciled = adopt_locked(std::move(entries), std::move(graph), *description);
    report.graph = LoadReport::Graph::kLoaded;
    report.graph_s = saved.seconds + seconds_since(start);  // read beside the records, then reconciled
    return report;
  }
  std::fprintf(stderr, "srd index: no saved HNSW graph could be loaded (%s): building it for %lld shapes\n",
               why.c_str(), static_cast<long long>(compatible));
  for (EntryPtr& e : entries) put_locked(std::move(e));
  build_ann_locked();
  report.graph = LoadReport::Graph::kBuilt;
  report.why_built = why;
  report.graph_s = seconds_since(start);
  const auto saving = std::chrono::steady_clock::now();
  try {
    save_locked(store);
  } catch (const Error& e) {  // the graph serves; the next start rebuilds it
    std::fprintf(stderr, "srd index: the HNSW graph was not saved: %s\n", e.what());
  }
  report.save_s = seconds_since(saving);
  return report;
}

int64_t ShapeIndex::adopt_locked(std::vector<EntryPtr> entries, std::unique_ptr<AnnIndex> graph,
                                 const v1::AnnGraph& saved) {
  std::unordered_map<std::string, uint32_t> label_of;
  label_of.reserve(static_cast<size_t>(saved.label_ids_size()));
  for (int label = 0; label < saved.label_ids_size(); ++label)
    if (!saved.label_ids(label).empty()) label_of.emplace(saved.label_ids(label), static_cast<uint32_t>(label));
  const std::vector<uint32_t> live = graph->labels();
  const size_t slots = std::max<size_t>(static_cast<size_t>(saved.label_ids_size()), live.empty() ? 0 : live.back() + 1);
  slots_.assign(slots, nullptr);
  // The entries at their saved labels; the others (added after the save) after, at free labels.
  std::vector<EntryPtr> unplaced;
  for (EntryPtr& e : entries) {
    auto it = label_of.find(e->summary.id());
    if (it == label_of.end() || slots_[it->second]) {
      unplaced.push_back(std::move(e));
      continue;
    }
    compatible_ += e->compatible;
    slots_[it->second] = e;
    std::string id = e->summary.id();
    entries_.emplace(std::move(id), Stored{std::move(e), it->second});
  }
  for (uint32_t slot = static_cast<uint32_t>(slots); slot-- > 0;)
    if (!slots_[slot]) free_slots_.push_back(slot);  // ascending from the back
  int64_t changed = 0;
  for (uint32_t label : live)
    if (!slots_[label] || !slots_[label]->compatible) graph->erase(label), ++changed;
  const size_t bytes = static_cast<size_t>(graph->dimensions()) * sizeof(float);
  for (uint32_t slot = 0; slot < slots; ++slot) {
    const EntryPtr& e = slots_[slot];
    if (!e || !e->compatible) continue;
    const float* v = graph->vector(slot);
    if (v && e->descriptor.size() * sizeof(float) == bytes && std::memcmp(v, e->descriptor.data(), bytes) == 0) continue;
    graph->put(slot, e->descriptor.data());
    ++changed;
  }
  ann_ = std::move(graph);
  for (EntryPtr& e : unplaced) put_locked(std::move(e)), ++changed;
  ann_dirty_ = changed > 0;
  return changed;
}

bool ShapeIndex::save_graph(ShapeStore& store) const {
  std::unique_lock lock(mutex_);
  if (!ann_ || !ann_dirty_) return false;
  save_locked(store);
  return true;
}

void ShapeIndex::save_locked(ShapeStore& store) const {
  v1::AnnGraph description;
  description.set_dimensions(ann_->dimensions());
  description.set_m(options_.ann.m);
  description.set_ef_construction(options_.ann.ef_construction);
  for (const EntryPtr& e : slots_) description.add_label_ids(e ? e->summary.id() : std::string());
  store.save_ann_graph(std::move(description), [&](const std::string& path) { ann_->save(path); });
  ann_dirty_ = false;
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
  ann_dirty_ = true;
}

void ShapeIndex::erase(const std::string& id) {
  std::unique_lock lock(mutex_);
  auto it = entries_.find(id);
  if (it == entries_.end()) return;
  const uint32_t slot = it->second.slot;
  if (it->second.entry->compatible) --compatible_;
  if (ann_) ann_->erase(slot), ann_dirty_ = true;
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

std::vector<std::string> ShapeIndex::spread_ids(int count) const {
  std::shared_lock lock(mutex_);
  std::vector<std::string> out;
  if (count <= 0 || compatible_ == 0) return out;
  const double step = std::max(1.0, static_cast<double>(compatible_) / count);
  double next = 0;
  int64_t seen = 0;  // compatible entries passed
  for (auto it = entries_.begin(); it != entries_.end() && static_cast<int>(out.size()) < count; ++it) {
    if (!it->second.entry->compatible) continue;
    if (static_cast<double>(seen++) >= next) {
      out.push_back(it->first);
      next += step;
    }
  }
  return out;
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
  const auto self = exclude_id.empty() ? entries_.end() : entries_.find(exclude_id);
  if (self != entries_.end()) --(self->second.entry->compatible ? out.considered : out.incompatible);

  std::vector<Scanned> scanned;
  if (exact || !ann_ || compatible_ < options_.ann_threshold) {
    scanned.reserve(static_cast<size_t>(out.considered));
    for (const auto& [id, stored] : entries_)
      if (stored.entry->compatible && id != exclude_id)
        scanned.push_back({retrieval_distance(query, stored.entry->descriptor), &stored.entry});
    out.candidates = keep_nearest(scanned, count > 0 ? count : out.considered);
    return out;
  }
  // The graph's candidates, then their exact distances; the query's own left out by its label.
  out.approximate = true;
  const int ask = std::max(options_.ann_oversample * count, count + 64) + 1;  // + 1: the query itself
  const uint32_t self_label = self == entries_.end() ? UINT32_MAX : self->second.slot;
  const std::vector<std::pair<float, uint32_t>> found = ann_->search(query.data(), ask);
  scanned.reserve(found.size());
  for (const auto& found_one : found) {
    const uint32_t label = found_one.second;
    const EntryPtr& e = slots_[label];
    if (label != self_label && e && e->compatible) scanned.push_back({retrieval_distance(query, e->descriptor), &e});
  }
  out.candidates = keep_nearest(scanned, count);
  return out;
}

}  // namespace srd::server
