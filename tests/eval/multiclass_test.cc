// The experiment's per-class tables and mean AP over classes (issue #18), on hand-made rows.
#include <gtest/gtest.h>

#include <cmath>

#include "experiment/experiment.h"

namespace viewaug {
namespace {

ExperimentResultRow Row(const std::string& cls, const std::string& train, const std::string& test, double ap,
                        int real = 10, int synth = 0) {
  return {train, 3, test, "voc07", ap, real, synth, cls};
}

TEST(Multiclass, MeanOverClassesAveragesEachCell) {
  const std::vector<ExperimentResultRow> rows = {
      Row("car", "Train", "test", 0.40), Row("car", "Train+synth", "test", 0.60, 10, 100),
      Row("chair", "Train", "test", 0.20), Row("chair", "Train+synth", "test", 0.30, 12, 90),
      Row("car", "Train", "test_rare", 0.10), Row("chair", "Train", "test_rare", std::nan(""))};
  const auto m = MeanOverClasses(rows);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0].cls, kMeanClass);
  EXPECT_EQ(m[0].train, "Train");
  EXPECT_NEAR(m[0].ap, 0.30, 1e-12);
  EXPECT_EQ(m[0].real, 20);
  EXPECT_NEAR(m[1].ap, 0.45, 1e-12);
  EXPECT_EQ(m[1].synth, 190);
  // A class without positives in the test set (NaN) is left out of the mean.
  EXPECT_EQ(m[2].test, "test_rare");
  EXPECT_NEAR(m[2].ap, 0.10, 1e-12);
  // One class: no mean rows.
  EXPECT_TRUE(MeanOverClasses({Row("car", "Train", "test", 0.4)}).empty());
}

TEST(Multiclass, MarkdownHasOneSectionPerClassAndTheMean) {
  std::vector<ExperimentResultRow> rows = {Row("car", "Train", "test", 0.40), Row("chair", "Train", "test", 0.20)};
  const auto m = MeanOverClasses(rows);
  rows.insert(rows.end(), m.begin(), m.end());
  const std::string md = ResultsMarkdown(rows);
  const size_t car = md.find("## class car"), chair = md.find("## class chair"), mean = md.find("## mean AP");
  ASSERT_NE(car, std::string::npos) << md;
  ASSERT_NE(chair, std::string::npos) << md;
  ASSERT_NE(mean, std::string::npos) << md;
  EXPECT_LT(car, chair);
  EXPECT_LT(chair, mean);
  EXPECT_NE(md.find("| Train | 10/0 | 40.0 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| Train | 10/0 | 20.0 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| Train | 20/0 | 30.0 |"), std::string::npos) << md;
  // A single class keeps the single-class layout (no class headings).
  const std::string one = ResultsMarkdown({Row("car", "Train", "test", 0.40)});
  EXPECT_EQ(one.find("class car"), std::string::npos);
  EXPECT_NE(one.find("## test (VOC2007 11-point AP)"), std::string::npos);
}

}  // namespace
}  // namespace viewaug
