// The subcommands of the `viewaug` CLI (DESIGN.md, "CLI contract"). Each Run<Name> takes the
// arguments after the subcommand name and returns the process exit code:
//   0 success, 1 failure (bad input, I/O error: one line naming the file and the problem),
//   2 invalid usage or, for `validate`, an invalid manifest.
// They live in the viewaug_cli library so tests can call them in-process.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace viewaug::cli {

using Args = std::vector<std::string>;

struct Command {
  std::string name;
  std::string summary;  // one line for `viewaug --help`
  std::function<int(const Args&)> run;
};

// Every subcommand, in the order `viewaug --help` lists them.
const std::vector<Command>& Commands();

// Dispatches argv (argv[0] = program) to a subcommand; prints usage on --help or a bad name.
int Main(int argc, char** argv);

int RunValidate(const Args& args);
int RunDatasetInfo(const Args& args);
int RunInspectMesh(const Args& args);
int RunRender(const Args& args);
int RunEval(const Args& args);
int RunTrain(const Args& args);
int RunDetect(const Args& args);
int RunAugment(const Args& args);
int RunMerge(const Args& args);
int RunExperiment(const Args& args);
int RunDemo(const Args& args);
int RunSynthesize(const Args& args);
int RunBuildDb(const Args& args);
int RunAlign(const Args& args);

}  // namespace viewaug::cli
