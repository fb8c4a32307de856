// A small facade over TBB so that algorithm code never names TBB (pbrt's ParallelFor).
// Thread count is set once by the program (CLI --threads / manifest "threads") through a
// ThreadScope; with one thread every loop runs inline on the caller, in order.
#pragma once

#include <cstddef>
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

// Makes glibc keep freed memory for reuse (mmap threshold 256 MiB, trim threshold 1 GiB)
// instead of handing every large block back to the kernel: the planes of a G-buffer, the
// levels of a feature pyramid and the SVM's feature vectors are freed and allocated again
// many times, and each fresh block faults its pages in anew (a 512x512 G-buffer is 25 MB, 6400
// page faults per frame). Called once by the CLI before any work; a no-op elsewhere than glibc.
void RetainFreedMemory();

// Calls fn(i) for every i in [begin, end), in parallel chunks of at least `grain` indices.
// Requires: fn is safe to call concurrently for distinct i. If any call throws, the first
// exception (by index order among those observed) is rethrown after the loop ends.
void ParallelFor(int64_t begin, int64_t end, const std::function<void(int64_t)>& fn,
                 int64_t grain = 1);

// Like ParallelFor but hands out half-open ranges [lo, hi): cheaper for tiny bodies.
void ParallelForRange(int64_t begin, int64_t end,
                      const std::function<void(int64_t lo, int64_t hi)>& fn, int64_t grain = 1);

// A budget of bytes shared by the tasks of a parallel loop, so that the loop's peak memory does
// not grow with the thread count. Acquire(b) blocks until b bytes fit beside those held (a request
// above the whole budget is granted alone, when nothing else is held); Release gives them back.
// Requires: each task acquires at most one reservation at a time (no nesting), so holders always
// finish and waiters always wake.
class MemoryBudget {
 public:
  explicit MemoryBudget(size_t bytes);
  ~MemoryBudget();
  void Acquire(size_t bytes);
  void Release(size_t bytes);
  size_t peak() const;  // the most bytes held at once so far

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Holds a reservation for its lifetime.
class MemoryReservation {
 public:
  MemoryReservation(MemoryBudget* budget, size_t bytes) : budget_(budget), bytes_(bytes) { budget_->Acquire(bytes_); }
  ~MemoryReservation() { budget_->Release(bytes_); }
  MemoryReservation(const MemoryReservation&) = delete;
  MemoryReservation& operator=(const MemoryReservation&) = delete;

 private:
  MemoryBudget* budget_;
  size_t bytes_;
};

}  // namespace viewaug
