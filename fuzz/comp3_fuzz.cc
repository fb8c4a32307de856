// libFuzzer target: the comp3 detections reader (fuzz/harness.h). Seeds: fuzz/corpus/comp3/. Run: scripts/fuzz.sh SECONDS comp3
#define VIEWAUG_FUZZ_COMP3
#include "fuzz/harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  viewaug::fuzz::Comp3(viewaug::fuzz::AsString(data, size));
  return 0;
}
