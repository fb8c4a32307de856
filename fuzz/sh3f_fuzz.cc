// libFuzzer target: Sweet Home 3D .sh3f catalogs (fuzz/harness.h). Seeds: fuzz/corpus/sh3f/. Run: scripts/fuzz.sh SECONDS sh3f
#define VIEWAUG_FUZZ_MESH
#include "fuzz/harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  viewaug::fuzz::Sh3f(viewaug::fuzz::AsString(data, size));
  return 0;
}
