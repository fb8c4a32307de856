// Crash-resume (issue 9): `viewaug augment` SIGKILLed at random moments, then rerun, must end
// byte-identical to an uninterrupted run (timing.json excluded: it holds wall-clock seconds)
// with no temporary (".tmp-") files left. Ten trials whose kill times come from a fixed seed,
// so a failure reproduces; the times are fractions of the measured uninterrupted run.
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
  int killed = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const fs::path out = dir / Str("k", trial);
    // Up to two kills per trial (the second lands in the resumed run), then a full rerun.
    const int kills = 1 + static_cast<int>(rng.UniformInt(2));
    std::string when;
    for (int k = 0; k < kills; ++k) {
      RunOptions o;
      o.kill_after_s = 0.02 + rng.Uniform() * ref.seconds;
      const RunResult r = RunViewaug({"augment", manifest, "-q", "--out", out.string()}, o);
      when += Str(" ", o.kill_after_s, r.killed_by_us ? "s(killed)" : "s(finished first)");
      if (r.killed_by_us) {
        ++killed;
      } else {
        ASSERT_TRUE(r.exited && r.exit_code == 0) << "trial " << trial << ": " << r.Describe();
      }
    }
    // A kill inside WriteFileAtomic leaves NAME.tmp-PID-N behind; the window is too short for
    // random kills to hit reliably, so plant such leftovers of a dead process (pid 999999999 is
    // above any pid_max) as well: the rerun must remove them.
    fs::create_directories(out / "JPEGImages");
    WriteFileAtomic(out / "JPEGImages" / "img0_o0_v00.jpg.tmp-999999999-0", "partial");
    WriteFileAtomic(out / "summary.json.tmp-999999999-1", "{");
    const RunResult r = RunViewaug({"augment", manifest, "-q", "--out", out.string()});
    ASSERT_TRUE(r.exited && r.exit_code == 0) << "trial " << trial << " rerun:" << when << "\n" << r.Describe();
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
  // The schedule must actually interrupt runs, or the test proves nothing.
  EXPECT_GE(killed, 8) << "too few kills landed before the run finished";
}

}  // namespace
}  // namespace viewaug::hardening
