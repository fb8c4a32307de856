#include "detectors/lda/whitening.h"

#include <filesystem>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/io.h"
#include "core/parallel.h"
#include "core/rng.h"

namespace viewaug {
namespace {

// A stationary moving-average field with known statistics:
//   x(r, c) = mu + A z(r, c) + B z(r, c + 1),  z iid N(0, I)
// so Gamma(0, 0) = A A^T + B B^T, Gamma(0, 1) = Cov(x(r,c), x(r,c+1)) = B A^T, and every other
// offset is 0.
struct MaField {
  Eigen::VectorXd mu;
  Eigen::MatrixXd A, B;
  explicit MaField(uint64_t seed) {
    Rng rng(seed);
    const int K = kFhogChannels;
    mu.resize(K);
    A.resize(K, K);
    B.resize(K, K);
    for (int i = 0; i < K; ++i) {
      mu[i] = rng.Uniform(0, 0.3);
      for (int j = 0; j < K; ++j) {
        A(i, j) = (i == j ? 0.1 : 0.0) + 0.02 * rng.Normal();
        B(i, j) = 0.03 * rng.Normal();
      }
    }
  }
  FhogMap Sample(int rows, int cols, Rng& rng) const {
    const int K = kFhogChannels;
    std::vector<Eigen::VectorXd> z(static_cast<size_t>(rows) * (cols + 1), Eigen::VectorXd(K));
    for (auto& v : z)
      for (int k = 0; k < K; ++k) v[k] = rng.Normal();
    FhogMap m(rows, cols);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) {
        const Eigen::VectorXd x = mu + A * z[r * (cols + 1) + c] + B * z[r * (cols + 1) + c + 1];
        for (int k = 0; k < K; ++k) m.at(r, c, k) = static_cast<float>(x[k]);
      }
    return m;
  }
};

TEST(Whitening, EstimatesKnownStationaryGaussian) {
  MaField field(7);
  Rng rng(3);
  std::vector<FhogMap> maps;
  for (int i = 0; i < 16; ++i) maps.push_back(field.Sample(40, 40, rng));
  const WhiteningStats s = EstimateWhiteningStats(maps, 4, "ma field");
  EXPECT_EQ(s.num_cells, 16 * 40 * 40);
  const Eigen::MatrixXd g00 = field.A * field.A.transpose() + field.B * field.B.transpose();
  const Eigen::MatrixXd g01 = field.B * field.A.transpose();
  // 25600 cells: entries of ~0.01 are estimated to within a few 1e-4 (Gamma(0, 1) is tapered
  // by 39/40, see EstimateWhiteningStats).
  EXPECT_LT((s.mu - field.mu).cwiseAbs().maxCoeff(), 6e-3);
  EXPECT_LT((s.Gamma(0, 0) - g00).cwiseAbs().maxCoeff(), 1.5e-3);
  EXPECT_LT((s.Gamma(0, 1) - g01).cwiseAbs().maxCoeff(), 1.5e-3);
  EXPECT_LT((s.Gamma(0, -1) - g01.transpose()).cwiseAbs().maxCoeff(), 1.5e-3);
  EXPECT_LT(s.Gamma(1, 0).cwiseAbs().maxCoeff(), 1.5e-3);
  EXPECT_LT(s.Gamma(2, -3).cwiseAbs().maxCoeff(), 1.5e-3);
  EXPECT_GT(g01.cwiseAbs().maxCoeff(), 5e-3);  // the test would notice a missing offset
}

TEST(Whitening, CalibratedScoresOfTheGaussianAreStandardNormal) {
  MaField field(11);
  Rng rng(5);
  std::vector<FhogMap> maps;
  for (int i = 0; i < 16; ++i) maps.push_back(field.Sample(40, 40, rng));
  const LdaWhitener lda(EstimateWhiteningStats(maps, 4, "ma field"), 1e-4);
  // A positive template that differs from the mean.
  FhogMap d = field.Sample(3, 4, rng);
  for (auto& v : d.data) v += 0.05f;
  const LdaExemplar e = lda.Train(d);
  const LdaExemplar batch = lda.TrainBatch({&d})[0];  // uncached factor: same exemplar
  EXPECT_EQ(batch.w, e.w);
  EXPECT_EQ(batch.a, e.a);
  EXPECT_EQ(batch.b, e.b);
  // The exemplar's negatives: fresh draws of the same field.
  double sum = 0, sum2 = 0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    const double sc = e.Score(field.Sample(3, 4, rng));
    sum += sc;
    sum2 += sc * sc;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.1);
  EXPECT_NEAR(sd, 1.0, 0.08);
  // And the positive itself scores far above the negatives.
  EXPECT_GT(e.Score(d), 5.0);
}

TEST(Whitening, SigmaFromPhotoGammaIsSymmetricPositiveDefinite) {
  const auto photos = DefaultLdaPhotos();
  if (photos.size() < 3) GTEST_SKIP() << "opencv-doc sample photos not installed";
  LdaLearnOptions o;
  o.max_offset = 8;
  o.scales = {0.5};
  const WhiteningStats s = LearnImageStats({photos[0], photos[1], photos[2]}, o);
  const Eigen::MatrixXd sigma = BuildSigma(s, 5, 7, 0.0);
  EXPECT_LT((sigma - sigma.transpose()).cwiseAbs().maxCoeff(), 1e-12);
  const Eigen::MatrixXd reg = BuildSigma(s, 5, 7, 0.01);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(reg);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
  EXPECT_GE(eig.eigenvalues().minCoeff(), 0.01 - 1e-9);  // the biased estimator is PSD
  LdaWhitener lda(s, 0.01);
  EXPECT_EQ(lda.Factor(5, 7).info(), Eigen::Success);
  // Blocks follow the Toeplitz rule: cell (1,2) vs (3,1) is Gamma(2, -1).
  const int K = kFhogChannels;
  EXPECT_LT((sigma.block((1 * 7 + 2) * K, (3 * 7 + 1) * K, K, K) - s.Gamma(2, -1))
                .cwiseAbs()
                .maxCoeff(),
            1e-15);
}

// Learning sums in a fixed order whatever the schedule: the saved statistics are the same bytes
// for 1 and 2 threads (the CLI's build-db reuses them; tests/hardening checks its database).
TEST(Whitening, LearningIsTheSameForOneAndTwoThreads) {
  const std::string photo = "/usr/share/doc/opencv-doc/examples/data/fruits.jpg";
  if (!std::filesystem::exists(photo)) GTEST_SKIP() << "needs opencv-doc's example photos";
  LdaLearnOptions o;
  o.max_offset = 8;
  o.mask_images = 9;
  o.mask_size = 96;
  o.scales = {1.0, 0.5};
  std::string bytes[2];
  for (int t : {1, 2}) {
    ThreadScope threads(t);
    LdaStats stats;
    stats.image = LearnImageStats({photo, photo}, o);
    stats.mask = LearnMaskStats(o);
    const auto path = std::filesystem::temp_directory_path() / "viewaug_lda_threads.bin";
    SaveLdaStats(path.string(), stats);
    bytes[t - 1] = ReadFile(path);
    std::filesystem::remove(path);
  }
  EXPECT_GT(bytes[0].size(), 10000u);
  EXPECT_TRUE(bytes[0] == bytes[1]);
}

TEST(Whitening, MaskStatsAndFileRoundTrip) {
  LdaLearnOptions o;
  o.max_offset = 5;
  o.mask_images = 12;
  o.mask_size = 96;
  o.scales = {1.0};
  LdaStats stats;
  stats.mask = LearnMaskStats(o);
  stats.image = stats.mask;
  stats.image.description = "copy";
  const auto path = std::filesystem::temp_directory_path() / "viewaug_lda_roundtrip.bin";
  SaveLdaStats(path.string(), stats);
  const LdaStats back = LoadLdaStats(path.string());
  EXPECT_EQ(back.mask.description, stats.mask.description);
  EXPECT_EQ(back.image.description, "copy");
  EXPECT_EQ(back.mask.num_cells, stats.mask.num_cells);
  EXPECT_EQ((back.mask.mu - stats.mask.mu).norm(), 0.0);
  EXPECT_EQ((back.mask.Gamma(3, -2) - stats.mask.Gamma(3, -2)).norm(), 0.0);
  // Masks have edges: the mean cell is not zero.
  EXPECT_GT(stats.mask.mu.sum(), 0.0);
  // Corrupt files are InputErrors naming the file.
  std::string data = ReadFile(path);
  WriteFileAtomic(path, data.substr(0, data.size() / 2));
  try {
    LoadLdaStats(path.string());
    FAIL() << "no error for a truncated file";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos);
  }
  data[12] = 9;  // version byte
  WriteFileAtomic(path, data);
  EXPECT_THROW(LoadLdaStats(path.string()), InputError);
  std::filesystem::remove(path);
}

TEST(Whitening, RejectsTemplatesLargerThanTheStatistics) {
  MaField field(1);
  Rng rng(1);
  const LdaWhitener lda(EstimateWhiteningStats({field.Sample(10, 10, rng)}, 3, "f"), 0.01);
  EXPECT_THROW(lda.Train(FhogMap(4, 2)), InputError);
  EXPECT_NO_THROW(lda.Train(FhogMap(3, 3)));
}

}  // namespace
}  // namespace viewaug
