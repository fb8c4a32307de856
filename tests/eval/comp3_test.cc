#include "eval/comp3.h"

#include <filesystem>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include "core/error.h"

namespace viewaug::eval {
namespace {

// Expects ParseComp3(text) to throw an InputError whose message contains every `parts`.
void ExpectError(const std::string& text, std::initializer_list<std::string> parts) {
  try {
    ParseComp3(text, "dets.txt");
    ADD_FAILURE() << "no error for: " << text;
  } catch (const InputError& e) {
    for (const std::string& p : parts)
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
          << "message '" << e.what() << "' lacks '" << p << "'";
  }
}

TEST(Comp3, ParsesLinesInFileOrder) {
  const std::string text =
      "000005 0.9 10 20 110.5 220\r\n"
      "\n"
      "   \t \n"
      "000007\t-1.5e-1  1 1 1 1\n"
      "000005 2 3 4 50 60";  // no final newline
  const std::vector<Detection> d = ParseComp3(text, "dets.txt");
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0].image_id, "000005");
  EXPECT_DOUBLE_EQ(d[0].score, 0.9);
  EXPECT_DOUBLE_EQ(d[0].box.xmin, 10);
  EXPECT_DOUBLE_EQ(d[0].box.ymin, 20);
  EXPECT_DOUBLE_EQ(d[0].box.xmax, 110.5);
  EXPECT_DOUBLE_EQ(d[0].box.ymax, 220);
  EXPECT_EQ(d[1].image_id, "000007");
  EXPECT_DOUBLE_EQ(d[1].score, -0.15);
  EXPECT_DOUBLE_EQ(d[1].box.Width(), 1.0);  // x2 == x1: a one-pixel box is allowed
  EXPECT_EQ(d[2].image_id, "000005");
  EXPECT_DOUBLE_EQ(d[2].box.ymax, 60);
  EXPECT_TRUE(ParseComp3("", "empty.txt").empty());
}

TEST(Comp3, ErrorsNameFileAndLine) {
  ExpectError("a 1 1 1 2 2\nb 1 1 1 2\n", {"dets.txt:2:", "expected 6 fields", "got 5"});
  ExpectError("a 1 1 1 2 2 7\n", {"dets.txt:1:", "got 7"});
  ExpectError("\n\na 0.5 1 1 2 2\nb nan 1 1 2 2\n", {"dets.txt:4:", "score is NaN"});
  ExpectError("a 0.5 1 1 NaN 2\n", {"dets.txt:1:", "x2 is NaN"});
  ExpectError("a 0.5 1 1 inf 2\n", {"dets.txt:1:", "x2", "not finite"});
  ExpectError("a 0.5 1 1 1e999 2\n", {"dets.txt:1:", "not finite"});
  ExpectError("a 0.5x 1 1 2 2\n", {"dets.txt:1:", "score '0.5x' is not a number"});
  ExpectError("a 0.5 1 1 2 two\n", {"dets.txt:1:", "y2 'two'"});
  ExpectError("a 0.5 10 1 9 2\n", {"dets.txt:1:", "x2 = 9 is less than x1 = 10"});
  ExpectError("a 0.5 1 10 2 9.5\n", {"dets.txt:1:", "y2 = 9.5 is less than y1 = 10"});
}

TEST(Comp3, FormatRoundTripsExactly) {
  std::vector<Detection> d = {
      {"000001", 0.1 + 0.2, Box{1, 2, 3.25, 400}},
      {"img_2", -1e-300, Box{100.123456789012345, 5, 200, 6}},
      {"x", 3, Box{1, 1, 1, 1}},
  };
  const std::string text = FormatComp3(d);
  EXPECT_EQ(text.substr(0, text.find('\n')), "000001 0.30000000000000004 1 2 3.25 400");
  const std::vector<Detection> back = ParseComp3(text, "round-trip");
  ASSERT_EQ(back.size(), d.size());
  for (size_t i = 0; i < d.size(); ++i) {
    EXPECT_EQ(back[i].image_id, d[i].image_id);
    EXPECT_EQ(back[i].score, d[i].score);
    EXPECT_EQ(back[i].box.xmin, d[i].box.xmin);
    EXPECT_EQ(back[i].box.ymin, d[i].box.ymin);
    EXPECT_EQ(back[i].box.xmax, d[i].box.xmax);
    EXPECT_EQ(back[i].box.ymax, d[i].box.ymax);
  }
}

TEST(Comp3, WriteAndReadFile) {
  const fs::path dir = fs::temp_directory_path() / ("viewaug_comp3_test_" + std::to_string(::getpid()));
  const fs::path path = dir / "comp3_det_test_car.txt";
  WriteComp3(path, {{"a", 0.5, Box{1, 1, 10, 10}}});
  const std::vector<Detection> d = ReadComp3(path);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].image_id, "a");
  // A missing file is an InputError naming it.
  try {
    ReadComp3(dir / "missing.txt");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.txt"), std::string::npos);
  }
  // A bad line names the file path.
  WriteFileAtomic(path, "a 1 1 1\n");
  try {
    ReadComp3(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path.string() + ":1:"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewaug::eval
