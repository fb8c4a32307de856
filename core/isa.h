// Which instruction set the run-time dispatched kernels use (detectors/dpm/correlate.cc's filter
// correlations, augment/synth/guided.cc's accumulation). Every path computes the same
// arithmetic in the same order (the kernels' contracts say which), so the choice changes
// speed only, never a bit of the output: a model trained or a shard detected on an AVX-512
// node equals one made on an AVX2 node.
//
// The choice: the best the CPU has, lowered by the environment variable VIEWAUG_ISA
// (avx512 | avx2 | scalar, read once) and by SetIsaOverride (tests).
//
// Not covered: OpenCV's own run-time dispatch inside cv::resize, cv::GaussianBlur, ... (Debian's
// OpenCV picks its kernels itself; OPENCV_CPU_DISABLE steers it), and a build for another
// -march (VIEWAUG_MARCH) may round the plain C++ code differently (FMA contraction).
#pragma once

#include <optional>
#include <string>

namespace viewaug {

enum class Isa { kScalar = 0, kAvx2 = 1, kAvx512 = 2 };

// "scalar", "avx2", "avx512".
const char* IsaName(Isa isa);

// Parses an IsaName; nullopt for anything else.
std::optional<Isa> ParseIsa(const std::string& name);

// True when this CPU can run `isa` (AVX2 means AVX2 + FMA; AVX-512 means AVX-512F).
bool IsaSupported(Isa isa);

// The instruction set the kernels use now: the override if set, else VIEWAUG_ISA if set, else
// the best supported. Cheap (one atomic load after the first call). Throws InputError when
// VIEWAUG_ISA is not one of the names above or names an instruction set this CPU lacks.
Isa ActiveIsa();

// Forces `isa` (nullopt: back to VIEWAUG_ISA / the CPU's best) for every thread, for tests
// that compare the paths. Throws InputError when the CPU lacks `isa`. Not for use while
// kernels run on other threads (a kernel reads the choice once per call).
void SetIsaOverride(std::optional<Isa> isa);

}  // namespace viewaug
