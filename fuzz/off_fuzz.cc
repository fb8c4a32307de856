// libFuzzer target: OFF import (fuzz/harness.h). Seeds: fuzz/corpus/off/. Run: scripts/fuzz.sh SECONDS off
#define VIEWAUG_FUZZ_MESH
#include "fuzz/harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  viewaug::fuzz::Off(viewaug::fuzz::AsString(data, size));
  return 0;
}
