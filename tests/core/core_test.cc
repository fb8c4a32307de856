#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <set>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/rng.h"

namespace viewaug {
namespace {

TEST(Rng, DeterministicAndSeedSensitive) {
  Rng a(42), b(42), c(43);
  for (int i = 0; i < 100; ++i) {
    const uint64_t x = a.Next();
    EXPECT_EQ(x, b.Next());
    if (i == 0) {
      EXPECT_NE(x, c.Next());
    }
  }
}

TEST(Rng, UniformMomentsAndRange) {
  Rng r(7);
  double sum = 0, sum2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double u = r.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
    sum2 += u * u;
  }
  EXPECT_NEAR(sum / n, 0.5, 0.005);
  EXPECT_NEAR(sum2 / n - 0.25, 1.0 / 12, 0.005);
  double ns = 0, ns2 = 0;
  for (int i = 0; i < n; ++i) {
    const double g = r.Normal();
    ns += g;
    ns2 += g * g;
  }
  EXPECT_NEAR(ns / n, 0.0, 0.01);
  EXPECT_NEAR(ns2 / n, 1.0, 0.02);
}

TEST(Rng, DeriveSeedSeparatesItems) {
  std::set<uint64_t> seen;
  for (int obj = 0; obj < 5; ++obj)
    for (int view = 0; view < 30; ++view) seen.insert(DeriveSeed(1, "000123", obj, view));
  seen.insert(DeriveSeed(1, "000124", 0, 0));
  seen.insert(DeriveSeed(2, "000123", 0, 0));
  EXPECT_EQ(seen.size(), 5u * 30u + 2u);
  EXPECT_EQ(DeriveSeed(9, "x", 1, 2), DeriveSeed(9, "x", 1, 2));
}

TEST(Parallel, VisitsEveryIndexOnce) {
  for (int threads : {1, 2}) {
    ThreadScope scope(threads);
    std::vector<std::atomic<int>> hits(1000);
    ParallelFor(0, 1000, [&](int64_t i) { hits[i]++; }, 7);
    for (auto& h : hits) EXPECT_EQ(h.load(), 1);
  }
}

TEST(Parallel, OneThreadRunsInOrder) {
  ThreadScope scope(1);
  EXPECT_EQ(MaxThreads(), 1);
  std::vector<int64_t> order;
  ParallelFor(0, 50, [&](int64_t i) { order.push_back(i); });
  for (int i = 0; i < 50; ++i) EXPECT_EQ(order[i], i);
}

TEST(Parallel, RethrowsWorkerException) {
  ThreadScope scope(2);
  EXPECT_THROW(ParallelFor(0, 100, [](int64_t i) {
                 if (i == 37) throw InputError("bad item 37");
               }),
               InputError);
}

TEST(Progress, Format) {
  EXPECT_EQ(Progress::Format("align", 10, 40, 5.0), "align: 10/40 (25%), 2.00/s, ETA 15s");
  EXPECT_EQ(Progress::Format("mine", 3, 0, 1.5), "mine: 3, 2.00/s, 2s elapsed");
  EXPECT_EQ(Progress::Format("x", 40, 40, 125.0), "x: 40/40 (100%), 0.32/s, 2m5s elapsed");
}

class IoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("viewaug_io_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(IoTest, AtomicWriteLeavesNoTemporary) {
  WriteFileAtomic(dir_ / "sub" / "a.txt", "hello");
  EXPECT_EQ(ReadFile(dir_ / "sub" / "a.txt"), "hello");
  int n = 0;
  for (auto& e : fs::directory_iterator(dir_ / "sub")) (void)e, ++n;
  EXPECT_EQ(n, 1);
}

TEST_F(IoTest, MissingFileNamesPath) {
  try {
    ReadFile(dir_ / "nope.txt");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("nope.txt: file not found"), std::string::npos);
  }
}

TEST_F(IoTest, ImageErrors) {
  WriteFileAtomic(dir_ / "fake.png", "this is not a png");
  EXPECT_THROW(ReadImage(dir_ / "fake.png"), InputError);
  WriteFileAtomic(dir_ / "empty.jpg", "");
  EXPECT_THROW(ReadImage(dir_ / "empty.jpg"), InputError);
  cv::Mat img(20, 30, CV_8UC3, cv::Scalar(10, 20, 30));
  WriteImage(dir_ / "ok.png", img);
  const cv::Mat back = ReadImage(dir_ / "ok.png");
  EXPECT_EQ(back.cols, 30);
  EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0);
  // A truncated JPEG is reported, not a crash.
  WriteImage(dir_ / "ok.jpg", img);
  std::string bytes = ReadFile(dir_ / "ok.jpg");
  WriteFileAtomic(dir_ / "trunc.jpg", bytes.substr(0, bytes.size() / 3));
  try {
    const cv::Mat t = ReadImage(dir_ / "trunc.jpg");
    // libjpeg may decode a truncated file partially; either outcome is not a crash.
    EXPECT_EQ(t.cols, 30);
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("trunc.jpg"), std::string::npos);
  }
}

}  // namespace
}  // namespace viewaug
