// libFuzzer target: the manifest loader (fuzz/harness.h). Seeds: fuzz/corpus/manifest/. Run: scripts/fuzz.sh SECONDS manifest
#define VIEWAUG_FUZZ_MANIFEST
#include "fuzz/harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  viewaug::fuzz::Manifest(viewaug::fuzz::AsString(data, size));
  return 0;
}
