// A small facade over TBB so that algorithm code never names TBB (pbrt's ParallelFor).
// Thread count is set once by the program (CLI --threads / manifest "threads") through a
// ThreadScope; with one thread every loop runs inline on the caller, in order.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>

namespace viewaug {

// Limits the number of worker threads while alive, TBB's and OpenCV's (cv::setNumThreads to
// MaxThreads(), put back to its previous value on destruction). threads <= 0 means all
// hardware threads. Scopes nest (the smallest live limit applies: tbb::global_control) and
// must be destroyed in reverse order.
class ThreadScope {
 public:
  explicit ThreadScope(int threads);
  ~ThreadScope();
  ThreadScope(const ThreadScope&) = delete;
  ThreadScope& operator=(const ThreadScope&) = delete;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The number of threads parallel loops may use now (>= 1).
int MaxThreads();

// Calls fn(i) for every i in [begin, end), in parallel chunks of at least `grain` indices.
// Requires: fn is safe to call concurrently for distinct i. If any call throws, the first
// exception (by index order among those observed) is rethrown after the loop ends.
void ParallelFor(int64_t begin, int64_t end, const std::function<void(int64_t)>& fn,
                 int64_t grain = 1);

// Like ParallelFor but hands out half-open ranges [lo, hi): cheaper for tiny bodies.
void ParallelForRange(int64_t begin, int64_t end,
                      const std::function<void(int64_t lo, int64_t hi)>& fn, int64_t grain = 1);

}  // namespace viewaug
