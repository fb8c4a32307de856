// Registers tests/slurm/slurm_single_node.sh with ctest (through gtest_discover_tests): a real
// single-node Slurm (slurm-wlm + munge, installed when missing and root) runs
// scripts/slurm/augment_array.sh as a 4-task array + dependent merge job, and the merged output
// must equal a single-process `viewaug augment` run byte for byte. The script's exit code 77
// (Slurm cannot be installed or started, or data packages missing) becomes a GTEST_SKIP with
// the script's reason; any other non-zero code fails.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <string>

namespace {

TEST(Slurm, FourTaskArrayMergesToTheSingleProcessOutput) {
  const std::filesystem::path script = std::filesystem::path(VIEWAUG_SOURCE_DIR) / "tests/slurm/slurm_single_node.sh";
  ASSERT_TRUE(std::filesystem::exists(script)) << script;
  const std::string cmd = "'" + script.string() + "' '" + std::string(VIEWAUG_BINARY) + "' 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output, skip_reason;
  char line[4096];
  while (std::fgets(line, sizeof line, pipe)) {
    output += line;
    std::fputs(line, stdout);  // progress in the ctest log
    if (std::string(line).rfind("SKIP: ", 0) == 0) skip_reason = line + 6;
  }
  const int status = pclose(pipe);
  ASSERT_TRUE(WIFEXITED(status)) << "the script was killed\n" << output;
  const int code = WEXITSTATUS(status);
  if (code == 77) GTEST_SKIP() << "Slurm test skipped: " << skip_reason;
  EXPECT_EQ(code, 0) << output;
  EXPECT_NE(output.find("PASS:"), std::string::npos) << output;
}

}  // namespace
