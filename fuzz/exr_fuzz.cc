// libFuzzer target: the EXR readers (fuzz/harness.h). Seeds: fuzz/corpus/exr/. Run: scripts/fuzz.sh SECONDS exr
#define VIEWAUG_FUZZ_EXR
#include "fuzz/harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  viewaug::fuzz::Exr(viewaug::fuzz::AsString(data, size));
  return 0;
}
