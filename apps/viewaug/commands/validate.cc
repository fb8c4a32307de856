// viewaug validate MANIFEST...: exit 0 when every manifest is valid; otherwise exit 2 and one
// line per problem, "FILE:/json/pointer: message".
#include <iostream>

#include <nlohmann/json.hpp>

#include "apps/viewaug/commands/cli_util.h"
#include "datasets_manifest/manifest.h"

namespace viewaug::cli {

int RunValidate(const Args& args) {
  CLI::App app("Check manifests: exit 0 if valid, else exit 2 with one line per problem "
               "(FILE:/json/pointer: message).", "viewaug validate");
  std::vector<std::string> files;
  bool print = false, no_files = false;
  app.add_option("MANIFEST", files, "Manifest files (JSON)")->required();
  app.add_flag("--print", print, "Print each valid manifest with every default filled in");
  app.add_flag("--no-check-files", no_files, "Do not check that referenced files and folders exist");
  return RunApp(app, args, [&] {
    int bad = 0;
    for (const auto& f : files) {
      Manifest m;
      ManifestLoadOptions options;
      options.check_files = !no_files;
      const auto problems = ValidateManifest(f, &m, options);
      for (const auto& p : problems) std::cout << p << "\n";
      if (!problems.empty()) {
        ++bad;
      } else if (print) {
        std::cout << ManifestToJson(m).dump(2) << "\n";
      }
    }
    if (bad == 0 && !print) {
      std::cerr << "viewaug validate: " << files.size() << (files.size() == 1 ? " manifest" : " manifests")
                << " valid\n";
    }
    return bad == 0 ? 0 : 2;
  });
}

}  // namespace viewaug::cli
