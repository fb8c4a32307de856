// libFuzzer target: Pascal3D+ .mat records read with matio (fuzz/harness.h). Seeds: fuzz/corpus/pascal3d/. Run: scripts/fuzz.sh SECONDS pascal3d
#define VIEWAUG_FUZZ_PASCAL3D
#include "fuzz/harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  viewaug::fuzz::Pascal3d(viewaug::fuzz::AsString(data, size));
  return 0;
}
