// Crash-resume (issue 9): `viewaug augment` SIGKILLed at random moments, then rerun, must end
// byte-identical to an uninterrupted run (timing.json excluded: it holds wall-clock seconds)
// with no temporary (".tmp-") files left. Ten trials whose kill points come from a fixed seed,
// so a failure reproduces. A kill point is a number of finished files in the output folder
// (not a time: timed kills drifted past the end of the run on a loaded machine), so every
// planned kill lands before the run completes.
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/io.h"
#include "core/rng.h"
#include "tests/hardening/hardening_util.h"

namespace viewaug::hardening {
namespace {

TEST(CrashResume, KilledAugmentResumesToTheSameBytes) {
  TempDir dir("crash");
  std::vector<ImageRecord> recs;
  for (int i = 0; i < 4; ++i) recs.push_back(CarRecord(Str("img", i), 120, 90, {15.0 + 3 * i, 20, 90, 70}));
  WriteTinyVoc(dir / "voc", "train", recs);
  WriteAugmentManifest(dir / "m.json", dir / "voc", "train", dir / "unused", 3, 96, 2);
  const std::string manifest = (dir / "m.json").string();

  const RunResult ref = RunViewaug({"augment", manifest, "-q", "--out", (dir / "ref").string()});
  ASSERT_TRUE(ref.exited && ref.exit_code == 0) << ref.Describe();
  const auto expected = Snapshot(dir / "ref");
  ASSERT_GT(expected.size(), 20u);
  std::cerr << "uninterrupted augment: " << ref.seconds << " s, " << expected.size() << " files\n";

  Rng rng(DeriveSeed(2016, "crash-resume"));
  const int total = CountFinishedFiles(dir / "ref");  // timing.json included: the kill counts it too
  int killed = 0, planned = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const fs::path out = dir / Str("k", trial);
    // Up to two kills per trial (the second lands in the resumed run), then a full rerun. Each
    // at a file count drawn between what the folder holds and one short of the full output.
    const int kills = 1 + static_cast<int>(rng.UniformInt(2));
    std::string when;
    for (int k = 0; k < kills; ++k) {
      const int have = CountFinishedFiles(out);
      if (have + 1 > total - 1) break;
      RunOptions o;
      o.kill_watch_dir = out;
      o.kill_at_files = have + 1 + static_cast<int>(rng.UniformInt(total - 1 - have));
      ++planned;
      const RunResult r = RunViewaug({"augment", manifest, "-q", "--out", out.string()}, o);
      when += Str(" ", o.kill_at_files, r.killed_by_us ? " files(killed)" : " files(finished first)");
      if (r.killed_by_us) {
        ++killed;
      } else {
        ASSERT_TRUE(r.exited && r.exit_code == 0) << "trial " << trial << ": " << r.Describe();
      }
    }
    // A kill inside WriteFileAtomic leaves NAME.tmp-HOST-PID-N behind; the window is too short
    // for the kills to hit reliably, so plant such leftovers of a dead process of this host (pid
    // 999999999 is above any pid_max) as well: the rerun must remove them. One of another host
    // (a node sharing the folder, whose pid means nothing here) must stay.
    fs::create_directories(out / "JPEGImages");
    const std::string host = TemporaryHostName();
    WriteFileAtomic(out / "JPEGImages" / Str("img0_o0_v00.jpg.tmp-", host, "-999999999-0"), "partial");
    WriteFileAtomic(out / Str("summary.json.tmp-", host, "-999999999-1"), "{");
    const fs::path foreign = out / Str("coco.json.tmp-other", host, "-999999999-0");
    WriteFileAtomic(foreign, "{");
    const RunResult r = RunViewaug({"augment", manifest, "-q", "--out", out.string()});
    ASSERT_TRUE(r.exited && r.exit_code == 0) << "trial " << trial << " rerun:" << when << "\n" << r.Describe();
    EXPECT_TRUE(fs::exists(foreign)) << "trial " << trial << ": the rerun removed another host's temporary";
    fs::remove(foreign);
    const auto got = Snapshot(out);
    EXPECT_EQ(got.size(), expected.size()) << "trial " << trial << ", kills at" << when;
    for (const auto& [name, bytes] : expected) {
      auto it = got.find(name);
      EXPECT_TRUE(it != got.end() && it->second == bytes)
          << "trial " << trial << ", kills at" << when << ": " << name
          << (it == got.end() ? " is missing" : " differs from the uninterrupted run");
    }
    for (const auto& [name, bytes] : got)
      EXPECT_TRUE(expected.count(name)) << "trial " << trial << ", kills at" << when << ": extra file " << name;
    const auto tmps = TemporaryFiles(out);
    EXPECT_TRUE(tmps.empty()) << "trial " << trial << ", kills at" << when << ": " << tmps.size()
                              << " temporary files left, e.g. " << (tmps.empty() ? "" : tmps[0]);
  }
  // The schedule must actually interrupt runs, or the test proves nothing. A kill planned one
  // file short of the end can still miss (the last files come within a poll interval).
  EXPECT_GE(planned, 10);
  EXPECT_GE(killed, planned * 3 / 4) << "too few kills landed before the run finished";
}

}  // namespace
}  // namespace viewaug::hardening
