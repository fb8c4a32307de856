// `viewaug render` end to end on a small OBJ written by the test.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "apps/viewaug/commands/commands.h"
#include "augment/render/exr.h"
#include "tests/testing/testutil.h"

namespace viewaug {
namespace {

namespace fs = std::filesystem;

// A 2 x 1 x 1 box (OBJ, Y up, front +Z as Sweet Home 3D).
fs::path WriteBoxObj(const fs::path& dir) {
  const fs::path p = dir / "box.obj";
  std::ofstream o(p);
  o << "v -1 0 -0.5\nv 1 0 -0.5\nv 1 1 -0.5\nv -1 1 -0.5\nv -1 0 0.5\nv 1 0 0.5\nv 1 1 0.5\nv -1 1 0.5\n"
       "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n";
  return p;
}

TEST(RenderCli, WritesExrAndPreviews) {
  const testutil::TempDir tmp("render_cli_ok");
  const fs::path& dir = tmp.path();
  const fs::path obj = WriteBoxObj(dir);
  const fs::path out = dir / "out";
  const int rc = cli::RunRender({"--model", obj.string(), "--azimuth", "30", "--elevation", "20",
                                 "--distance", "3", "--focal-mm", "50", "--size", "64x48",
                                 "--ao-samples", "4", "--quiet", "--out", out.string()});
  ASSERT_EQ(rc, 0);
  for (const char* f : {"render.exr", "normals.png", "mask.png", "radiance.png", "material.png"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  const GBuffer g = ReadGBufferExr((out / "render.exr").string());
  EXPECT_EQ(g.width(), 64);
  EXPECT_EQ(g.height(), 48);
  const cv::Mat mask = cv::imread((out / "mask.png").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(mask.empty());
  // The box (longest side normalised to 1) seen from 3 units with a 50 mm lens covers a
  // sizeable central part of the image, and nothing at the corners.
  EXPECT_GT(cv::countNonZero(mask), 64 * 48 / 20);
  EXPECT_EQ(mask.at<uint8_t>(0, 0), 0);
  EXPECT_EQ(mask.at<uint8_t>(24, 32), 255);
  EXPECT_EQ(cv::countNonZero(mask), cv::countNonZero(g.mask));
}

TEST(RenderCli, BadInputFailsWithAMessage) {
  const testutil::TempDir tmp("render_cli_bad");
  const fs::path& dir = tmp.path();
  const fs::path obj = WriteBoxObj(dir);
  testing::internal::CaptureStderr();
  EXPECT_EQ(cli::RunRender({"--model", obj.string(), "--azimuth", "0", "--elevation", "0", "--distance",
                            "3", "--focal-mm", "50", "--size", "64by48", "--out", (dir / "o").string()}),
            2);  // invalid usage
  EXPECT_NE(testing::internal::GetCapturedStderr().find("--size"), std::string::npos);
  testing::internal::CaptureStderr();
  EXPECT_EQ(cli::RunRender({"--model", (dir / "missing.obj").string(), "--azimuth", "0", "--elevation", "0",
                            "--distance", "3", "--focal-mm", "50", "--size", "64x48", "--out",
                            (dir / "o").string()}),
            1);
  EXPECT_NE(testing::internal::GetCapturedStderr().find("missing.obj"), std::string::npos);
  testing::internal::CaptureStderr();
  EXPECT_EQ(cli::RunRender({"--model", obj.string(), "--size", "64x48"}), 2);  // usage
  testing::internal::GetCapturedStderr();
}

}  // namespace
}  // namespace viewaug
