// viewaug experiment MANIFEST --out DIR: the paper's AP tables (Tables 2 and 3) as one command.
#include <iostream>

#include "apps/viewaug/commands/cli_util.h"
#include "core/parallel.h"
#include "core/io.h"
#include "datasets_manifest/manifest.h"
#include "experiment/experiment.h"

namespace viewaug::cli {

int RunExperiment(const Args& args) {
  CLI::App app("Train the DPM detector on each training row of the manifest (e.g. Side, "
               "Side+synth, Full, Full+synth) for each N, evaluate VOC AP on the test sets, and "
               "write results.json, results.md and report.html. Reuses finished stages.",
               "viewaug experiment");
  std::string manifest_path, out;
  CommonOptions common;
  app.add_option("MANIFEST", manifest_path, "Manifest (JSON)")->required();
  app.add_option("--out", out, "Output folder (default: OUTPUT/experiment of the manifest)");
  AddCommonOptions(app, &common);
  return RunApp(app, args, [&] {
    ApplyCommonOptions(common);
    const Manifest m = LoadManifest(manifest_path);
    ThreadScope threads(common.threads > 0 ? common.threads : m.threads);
    const fs::path dir = out.empty() ? m.OutputDir() / "experiment" : fs::absolute(out);
    ExperimentRunOptions o;
    o.quiet = common.quiet;
    const auto rows = viewaug::RunExperiment(m, dir, o);
    std::cout << ResultsMarkdown(rows) << "Report: " << (dir / "report.html").string() << "\n";
    return 0;
  });
}

}  // namespace viewaug::cli
