// Replays every input the fuzzers found a bug with (tests/hardening/crashers/<target>/) and the
// seed corpus (fuzz/corpus/<target>/) through the same harnesses as the libFuzzer targets
// (fuzz/harness.h): bad input may only ever raise InputError, which the harness absorbs. Under
// scripts/test.sh --sanitize* this also re-checks them for memory errors and leaks.
#define VIEWAUG_FUZZ_ALL
#include "fuzz/harness.h"

#include <gtest/gtest.h>

#include <functional>
#include <map>

#include "core/io.h"

namespace viewaug::fuzz {
namespace {

namespace fs = std::filesystem;

const std::map<std::string, std::function<void(const std::string&)>>& Harnesses() {
  static const std::map<std::string, std::function<void(const std::string&)>> h = {
      {"manifest", Manifest}, {"voc", Voc},   {"rle", Rle},           {"obj", Obj},           {"off", Off},
      {"sh3f", Sh3f},         {"exr", Exr},   {"dpm_model", DpmModelFile}, {"comp3", Comp3},
      {"pascal3d", Pascal3d}};
  return h;
}

// Every file under ROOT/<target>/, by target.
std::vector<std::pair<std::string, fs::path>> Inputs(const fs::path& root) {
  std::vector<std::pair<std::string, fs::path>> out;
  for (const auto& [target, fn] : Harnesses()) {
    std::error_code ec;
    if (!fs::is_directory(root / target, ec)) continue;
    for (const auto& e : fs::directory_iterator(root / target))
      if (e.is_regular_file()) out.emplace_back(target, e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

void Replay(const fs::path& root, size_t min_inputs) {
  const auto inputs = Inputs(root);
  EXPECT_GE(inputs.size(), min_inputs) << root;
  for (const auto& [target, path] : inputs) {
    const std::string bytes = ReadFile(path);
    EXPECT_NO_THROW(Harnesses().at(target)(bytes)) << target << " harness on " << path;
  }
}

TEST(FuzzRegression, CrashersAreHandled) {
  Replay(fs::path(VIEWAUG_SOURCE_DIR) / "tests" / "hardening" / "crashers", 1);
}

TEST(FuzzRegression, SeedCorpusIsHandled) {
  Replay(fs::path(VIEWAUG_SOURCE_DIR) / "fuzz" / "corpus", 8);
}

// The crashers' messages, checked directly (the harness only checks the exception type).
TEST(FuzzRegression, ManifestNumberOverflowIsAnInputProblem) {
  const fs::path p = fs::path(VIEWAUG_SOURCE_DIR) / "tests/hardening/crashers/manifest/number_overflow.json";
  ManifestLoadOptions o;
  o.check_files = false;
  const auto problems = ValidateManifest(p, nullptr, o);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].rfind(p.string() + ": ", 0), 0u) << problems[0];
  EXPECT_NE(problems[0].find("number overflow"), std::string::npos) << problems[0];
}

TEST(FuzzRegression, ExrAttributeLargerThanTheFileIsRejectedBeforeAllocating) {
  const fs::path p = fs::path(VIEWAUG_SOURCE_DIR) / "tests/hardening/crashers/exr/huge_attribute.exr";
  try {
    (void)ReadExrChannels(p.string());
    FAIL() << "accepted " << p;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("claims"), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).rfind(p.string(), 0), 0u) << e.what();
  }
}

TEST(FuzzRegression, OffShorterThanItsHeaderIsAnInputError) {
  const fs::path p = fs::path(VIEWAUG_SOURCE_DIR) / "tests/hardening/crashers/sh3f/corrupt_entry_crc.sh3f";
  const std::string dir = (ScratchDir() / "off_short").string();
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(p, dir + "/Short.sh3f", std::filesystem::copy_options::overwrite_existing);
  LoadOptions o;
  o.sh3d_dir = dir;
  try {
    (void)LoadMesh("sh3d:Short/a", o);
    FAIL() << "loaded " << p;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("promises 5 vertices"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace viewaug::fuzz
