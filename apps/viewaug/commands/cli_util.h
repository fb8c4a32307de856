// Shared plumbing for subcommands: CLI11 parsing with the project's exit codes and one-line
// error reporting.
#pragma once

#include <functional>
#include <string>

#include <CLI/CLI.hpp>

#include "apps/viewaug/commands/commands.h"
#include "datasets_manifest/voc.h"

namespace viewaug::cli {

// Parses `args` into `app` (whose name is "viewaug NAME") and runs `body`. Maps --help to exit
// 0 with the help text on stdout, a usage error to 2, an InputError to 1 with its message on
// stderr as "viewaug NAME: error: MESSAGE", any other exception to 1 as an internal error.
int RunApp(CLI::App& app, const Args& args, const std::function<int()>& body);

// Adds the common options --threads and --quiet/--verbose; returns the thread count holder.
struct CommonOptions {
  int threads = 0;  // 0 = all hardware threads
  bool quiet = false;
  bool verbose = false;
};
void AddCommonOptions(CLI::App& app, CommonOptions* options);
void ApplyCommonOptions(const CommonOptions& options);

// Image set `set` of the VOC root `voc_root`; with a non-empty `pascal3d_root` (--pascal3d) as
// a Pascal3D+ dataset: the viewpoints of every class folder's records are attached
// (datasets_manifest/dataset_loader.h), and unmatched records are reported as a warning.
VocDataset LoadCliDataset(const std::string& voc_root, const std::string& pascal3d_root,
                          const std::string& set, const VocLoadOptions& options = {});

}  // namespace viewaug::cli
