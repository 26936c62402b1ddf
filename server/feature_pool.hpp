#pragma once
// The feature computations (docs/design.md §6: one shape's pipeline in one task, many shapes in
// parallel): `workers` threads, each running its shapes inside its own one-slot task arena, so
// a shape's TBB loops run on its thread (no oversubscription, and ingestion never takes the
// threads of queries); a bounded count of computations running or queued (back-pressure).
// Destruction runs what is queued, then joins the threads.

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace srd::server {

class FeaturePool {
 public:
  FeaturePool(int workers, int limit);
  ~FeaturePool();
  FeaturePool(const FeaturePool&) = delete;
  FeaturePool& operator=(const FeaturePool&) = delete;

  // False when `limit` computations are already running or queued.
  bool try_submit(std::function<void()> work) { return push(std::move(work), true); }
  // For streams, which bound themselves by their window.
  void submit(std::function<void()> work) { push(std::move(work), false); }
  // Until nothing runs or is queued.
  void wait_idle();
  int in_flight() const;
  int workers() const { return static_cast<int>(threads_.size()); }

 private:
  bool push(std::function<void()> work, bool bounded);
  void run_worker();

  const int limit_;
  mutable std::mutex mutex_;
  std::condition_variable ready_, idle_;
  std::deque<std::function<void()>> queue_;
  int in_flight_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace srd::server
