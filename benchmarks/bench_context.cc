// Linked into every benchmark program. Makes the allocator keep freed memory, as the viewaug
// CLI does (core/parallel.h: RetainFreedMemory; VIEWAUG_BENCH_RETAIN_MEMORY=0 measures without),
// and adds the machine facts a figure depends on to the
// benchmark JSON's "context" (scripts/bench.sh copies them into bench.json), so that figures
// from two machines are never compared blind:
//   isa        the instruction set of the run-time dispatched kernels (core/isa.h: the DPM
//              filter correlations, the guided synthesis accumulation), after VIEWAUG_ISA;
//   cpu_model  /proc/cpuinfo's "model name";
//   cpu_avx512 / cpu_avx2  whether the CPU has AVX-512F / AVX2 + FMA (what Embree and
//              OpenCV may use on their own, whatever VIEWAUG_ISA says).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <fstream>
#include <string>

#include "core/isa.h"
#include "core/parallel.h"

namespace {

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
    }
  return "unknown";
}

const bool kRegistered = [] {
  const char* retain = std::getenv("VIEWAUG_BENCH_RETAIN_MEMORY");
  const bool retained = !(retain && std::string(retain) == "0");
  if (retained) viewaug::RetainFreedMemory();
  benchmark::AddCustomContext("retain_freed_memory", retained ? "1" : "0");
  benchmark::AddCustomContext("isa", viewaug::IsaName(viewaug::ActiveIsa()));
  benchmark::AddCustomContext("cpu_model", CpuModel());
  benchmark::AddCustomContext("cpu_avx512", viewaug::IsaSupported(viewaug::Isa::kAvx512) ? "1" : "0");
  benchmark::AddCustomContext("cpu_avx2", viewaug::IsaSupported(viewaug::Isa::kAvx2) ? "1" : "0");
  return true;
}();

}  // namespace
