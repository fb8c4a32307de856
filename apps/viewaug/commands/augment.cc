// viewaug augment MANIFEST [--out DIR] [--threads T] [--shard K/N] [--strict] [--max-objects N]
//                 [--align-only] [--align-from DIR[,DIR...]]
// viewaug merge SHARD_DIR... --out DIR
#include <iostream>
#include <sstream>

#include "apps/viewaug/commands/cli_util.h"
#include "augment/pipeline/augment.h"
#include "core/log.h"
#include "core/parallel.h"
#include "datasets_manifest/manifest.h"

namespace viewaug::cli {

namespace {
// "K/N" -> (K, N).
bool ParseShard(const std::string& s, int* k, int* n) {
  const size_t slash = s.find('/');
  if (slash == std::string::npos) return false;
  try {
    size_t a = 0, b = 0;
    *k = std::stoi(s.substr(0, slash), &a);
    *n = std::stoi(s.substr(slash + 1), &b);
    return a == slash && b == s.size() - slash - 1 && *n >= 1 && *k >= 0 && *k < *n;
  } catch (const std::exception&) {
    return false;
  }
}
}  // namespace

int RunAugment(const Args& args) {
  CLI::App app("The main job: align every annotated object of the manifest's augment sets, "
               "synthesize novel views, composite them into training images and write a VOC "
               "dataset (plus COCO / YOLO). Resumable; deterministic for any thread count or sharding.",
               "viewaug augment");
  std::string manifest_path, out, shard = "0/1";
  bool strict = false;
  int max_objects = -1;
  CommonOptions common;
  app.add_option("MANIFEST", manifest_path, "Manifest (JSON)")->required();
  app.add_option("--out", out, "Output folder (default: the manifest's output.dir)");
  app.add_option("--shard", shard, "Run shard K of N (K/N, 0-based); join shards with viewaug merge")->capture_default_str();
  app.add_flag("--strict", strict, "Fail when any object is skipped");
  app.add_option("--max-objects", max_objects, "Stop after this many objects (a quick preview)");
  bool align_only = false;
  std::vector<std::string> align_from;
  app.add_flag("--align-only", align_only,
               "Only align this shard's sources (align/), nothing else: the first phase of a sharded run "
               "with the front/rear vote (docs/cluster.md)");
  app.add_option("--align-from", align_from,
                 "Output folders of other runs (e.g. the --align-only shards), comma-separated or the flag "
                 "repeated, whose alignments are taken when made from the same inputs, instead of aligning again")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);  // one folder list per flag: MANIFEST stays positional
  AddCommonOptions(app, &common);
  return RunApp(app, args, [&] {
    ApplyCommonOptions(common);
    Manifest m = LoadManifest(manifest_path);
    if (!out.empty()) m.output.dir = fs::absolute(out).string();
    AugmentRunOptions o;
    if (!ParseShard(shard, &o.shard, &o.num_shards)) {
      std::cerr << "viewaug augment: --shard " << shard << " is not K/N with 0 <= K < N\n";
      return 2;
    }
    o.strict = strict;
    o.quiet = common.quiet;
    o.max_objects = max_objects;
    o.align_only = align_only;
    for (const auto& list : align_from) {
      std::stringstream ss(list);
      for (std::string d; std::getline(ss, d, ',');)
        if (!d.empty()) o.align_from.push_back(d);
    }
    ThreadScope threads(common.threads > 0 ? common.threads : m.threads);
    const AugmentSummary s = RunAugmentation(m, o);
    for (const auto& p : s.problems) std::cerr << p << "\n";
    if (align_only) {
      std::cout << "objects " << s.objects << ", aligned " << s.aligned << " (" << s.alignments_made
                << " made, the others reused), not aligned " << s.skipped << "\n"
                << "output: " << m.OutputDir().string() << "\n";
      return 0;
    }
    std::cout << "objects " << s.objects << ", aligned " << s.aligned << ", skipped " << s.skipped
              << ", views written " << s.views_written << ", reused " << s.views_reused << "\n";
    std::cout << "alignments made this run: " << s.alignments_made
              << " (the others read from align/ or --align-from; the vote's pass over every shard's voters included)\n";
    if (s.voted > 0)
      std::cout << "front/rear vote: " << s.voted << " objects voted, " << s.turned
                << " turned (front_rear_vote.json)\n";
    std::cout << "output: " << m.OutputDir().string() << "\n";
    return 0;
  });
}

int RunMerge(const Args& args) {
  CLI::App app("Join the outputs of `viewaug augment --shard K/N` runs into one dataset "
               "(byte-identical to a single-process run).", "viewaug merge");
  std::vector<std::string> shards;
  std::string out;
  app.add_option("SHARD_DIR", shards, "Shard output folders")->required();
  app.add_option("--out", out, "Merged output folder")->required();
  CommonOptions common;
  AddCommonOptions(app, &common);  // -q / -v / --threads, as every command takes them
  return RunApp(app, args, [&] {
    ApplyCommonOptions(common);
    ThreadScope threads(common.threads);
    std::vector<fs::path> dirs(shards.begin(), shards.end());
    MergeShards(dirs, out);
    if (!common.quiet) std::cout << "merged " << dirs.size() << " shards into " << out << "\n";
    return 0;
  });
}

}  // namespace viewaug::cli
