#include "apps/viewaug/commands/cli_util.h"

#include <iostream>

#include "core/error.h"
#include "core/log.h"
#include "datasets_manifest/dataset_loader.h"

namespace viewaug::cli {

int RunApp(CLI::App& app, const Args& args, const std::function<int()>& body) {
  // CLI11 wants the arguments in reverse order when given a vector.
  std::vector<std::string> reversed(args.rbegin(), args.rend());
  try {
    app.parse(reversed);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return 0;
  } catch (const CLI::CallForAllHelp&) {
    std::cout << app.help("", CLI::AppFormatMode::All);
    return 0;
  } catch (const CLI::ParseError& e) {
    std::cerr << app.get_name() << ": " << e.what() << "\n"
              << "Run '" << app.get_name() << " --help' for usage.\n";
    return 2;
  }
  try {
    return body();
  } catch (const InputError& e) {
    std::cerr << app.get_name() << ": error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << app.get_name() << ": internal error: " << e.what() << "\n";
    return 1;
  }
}

void AddCommonOptions(CLI::App& app, CommonOptions* o) {
  app.add_option("--threads", o->threads, "Worker threads (0 = all cores, 1 = run inline)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("-q,--quiet", o->quiet, "Only print errors");
  app.add_flag("-v,--verbose", o->verbose, "Print debug messages");
}

void ApplyCommonOptions(const CommonOptions& o) {
  if (o.quiet) SetLogLevel(LogLevel::kError);
  if (o.verbose) SetLogLevel(LogLevel::kDebug);
}

VocDataset LoadCliDataset(const std::string& voc_root, const std::string& pascal3d_root,
                          const std::string& set, const VocLoadOptions& options) {
  DatasetSpec d;
  d.name = voc_root;
  d.root = voc_root;
  if (!pascal3d_root.empty()) {
    d.format = "pascal3d";
    d.pascal3d = pascal3d_root;
  }
  DatasetLoadOptions o;
  o.voc = options;
  return LoadDataset(d, set, o);
}

}  // namespace viewaug::cli
