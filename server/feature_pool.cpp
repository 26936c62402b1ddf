#include "server/feature_pool.hpp"

#include <algorithm>

#include <tbb/task_arena.h>

namespace srd::server {

FeaturePool::FeaturePool(int workers, int limit) : limit_(limit) {
  for (int i = 0; i < std::max(1, workers); ++i) threads_.emplace_back([this] { run_worker(); });
}

FeaturePool::~FeaturePool() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  ready_.notify_all();
  for (auto& t : threads_) t.join();
}

void FeaturePool::run_worker() {
  tbb::task_arena arena(1);
  for (;;) {
    std::function<void()> work;
    {
      std::unique_lock lock(mutex_);
      ready_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping, and drained
      work = std::move(queue_.front());
      queue_.pop_front();
    }
    arena.execute([&] { work(); });
    std::lock_guard lock(mutex_);
    if (--in_flight_ == 0) idle_.notify_all();
  }
}

void FeaturePool::wait_idle() {
  std::unique_lock lock(mutex_);
  idle_.wait(lock, [&] { return in_flight_ == 0; });
}

int FeaturePool::in_flight() const {
  std::lock_guard lock(mutex_);
  return in_flight_;
}

bool FeaturePool::push(std::function<void()> work, bool bounded) {
  {
    std::lock_guard lock(mutex_);
    if (bounded && in_flight_ >= limit_) return false;
    ++in_flight_;
    queue_.push_back(std::move(work));
  }
  ready_.notify_one();
  return true;
}

}  // namespace srd::server
