#include "core/parallel.h"

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <opencv2/core/utility.hpp>

#include <algorithm>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace viewaug {

void RetainFreedMemory() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
}

struct ThreadScope::Impl {
  std::unique_ptr<tbb::global_control> control;
  int previous_opencv_threads = 0;
};

ThreadScope::ThreadScope(int threads) : impl_(std::make_unique<Impl>()) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  impl_->control = std::make_unique<tbb::global_control>(
      tbb::global_control::max_allowed_parallelism, static_cast<size_t>(threads));
  // OpenCV keeps a pool of its own (one thread per core by default), which --threads must bound
  // too. With OpenCV's TBB backend (Debian's build) its workers also count against the
  // global_control above, so OpenCV calls inside our parallel loops cannot oversubscribe; with
  // another backend they could use up to `threads` more.
  impl_->previous_opencv_threads = cv::getNumThreads();
  cv::setNumThreads(MaxThreads());  // what TBB now allows (the smallest live scope, the cores)
}
ThreadScope::~ThreadScope() { cv::setNumThreads(impl_->previous_opencv_threads); }

int MaxThreads() {
  const int arena = tbb::this_task_arena::max_concurrency();
  const int global = static_cast<int>(
      tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
  return std::max(1, std::min(arena, global));
}

void ParallelForRange(int64_t begin, int64_t end,
                      const std::function<void(int64_t, int64_t)>& fn, int64_t grain) {
  if (end <= begin) return;
  if (grain < 1) grain = 1;
  if (MaxThreads() == 1 || end - begin <= grain) {
    fn(begin, end);
    return;
  }
  std::mutex mu;
  std::exception_ptr first;
  int64_t first_index = end;
  tbb::parallel_for(tbb::blocked_range<int64_t>(begin, end, grain),
                    [&](const tbb::blocked_range<int64_t>& r) {
                      try {
                        fn(r.begin(), r.end());
                      } catch (...) {
                        std::lock_guard<std::mutex> lock(mu);
                        if (r.begin() < first_index) {
                          first_index = r.begin();
                          first = std::current_exception();
                        }
                      }
                    });
  if (first) std::rethrow_exception(first);
}

void ParallelFor(int64_t begin, int64_t end, const std::function<void(int64_t)>& fn,
                 int64_t grain) {
  ParallelForRange(
      begin, end,
      [&](int64_t lo, int64_t hi) {
        for (int64_t i = lo; i < hi; ++i) fn(i);
      },
      grain);
}

struct MemoryBudget::Impl {
  size_t budget, held = 0, peak = 0;
  mutable std::mutex mutex;
  std::condition_variable freed;
};

MemoryBudget::MemoryBudget(size_t bytes) : impl_(std::make_unique<Impl>()) { impl_->budget = bytes; }
MemoryBudget::~MemoryBudget() = default;

void MemoryBudget::Acquire(size_t bytes) {
  std::unique_lock<std::mutex> lock(impl_->mutex);
  impl_->freed.wait(lock, [&] { return impl_->held == 0 || impl_->held + bytes <= impl_->budget; });
  impl_->held += bytes;
  impl_->peak = std::max(impl_->peak, impl_->held);
}

void MemoryBudget::Release(size_t bytes) {
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->held -= std::min(bytes, impl_->held);
  }
  impl_->freed.notify_all();
}

size_t MemoryBudget::peak() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->peak;
}

}  // namespace viewaug
