#pragma once
// Wall-clock timing of pipeline stages, in milliseconds: the one clock every layer reports with
// (ShapeFeatures::timings_ms, MatchResult::timings_ms, the server's request log).

#include <chrono>
#include <map>
#include <string>

namespace srd {

using Clock = std::chrono::steady_clock;

// Milliseconds from `start` to now.
inline double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// Records consecutive stages into a timings map: stage("x") stores the time since the previous
// stage (or construction) under "x".
class StageTimer {
 public:
  explicit StageTimer(std::map<std::string, double>& timings) : timings_(timings) {}
  void stage(const char* name) {
    const Clock::time_point now = Clock::now();
    timings_[name] = std::chrono::duration<double, std::milli>(now - last_).count();
    last_ = now;
  }

 private:
  std::map<std::string, double>& timings_;
  Clock::time_point last_ = Clock::now();
};

}  // namespace srd
