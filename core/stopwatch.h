// Wall and CPU time of a stretch of work, for the timing.json files (never part of compared output).
#pragma once

#include <sys/resource.h>

#include <chrono>

namespace viewaug {

// Wall seconds (steady clock) and CPU seconds of the whole process (user + system, every thread)
// since construction or the last Restart().
class Stopwatch {
 public:
  Stopwatch() { Restart(); }
  void Restart() {
    wall0_ = std::chrono::steady_clock::now();
    cpu0_ = ProcessCpuSeconds();
  }
  double WallSeconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0_).count();
  }
  double CpuSeconds() const { return ProcessCpuSeconds() - cpu0_; }

  static double ProcessCpuSeconds() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
    return s(u.ru_utime) + s(u.ru_stime);
  }

 private:
  std::chrono::steady_clock::time_point wall0_;
  double cpu0_ = 0;
};

}  // namespace viewaug
