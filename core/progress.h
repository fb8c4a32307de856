// Progress of a long job: done/total, rate and ETA. On a TTY it redraws one line; otherwise it
// prints a plain line at most every `interval_s` seconds (and at the end), so logs stay short.
// Thread-safe: Add() may be called from parallel workers.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace viewaug {

class Progress {
 public:
  // total may be 0 when unknown. quiet suppresses all output (tests).
  Progress(std::string label, int64_t total, bool quiet = false, double interval_s = 5.0);
  ~Progress();
  void Add(int64_t n = 1);
  // Prints the final line (idempotent; also called by the destructor).
  void Finish();
  int64_t done() const { return done_.load(); }

  // Formats "label: 12/40 (30%), 3.1/s, ETA 9s" for the given state (exposed for tests).
  static std::string Format(const std::string& label, int64_t done, int64_t total,
                            double elapsed_s);

 private:
  void Print(bool final);
  std::string label_;
  int64_t total_;
  bool quiet_;
  bool tty_;
  double interval_s_;
  std::atomic<int64_t> done_{0};
  std::atomic<bool> finished_{false};
  std::chrono::steady_clock::time_point start_;
  // steady_clock ticks of the last print. Atomic: Add() reads it without the lock (the cheap
  // early-out of every call) while the thread holding mu_ updates it.
  std::atomic<std::chrono::steady_clock::rep> last_print_;
  std::mutex mu_;  // serialises Print()
};

}  // namespace viewaug
