// libFuzzer target: VOC annotations and image-set files (fuzz/harness.h). Seeds: fuzz/corpus/voc/. Run: scripts/fuzz.sh SECONDS voc
#define VIEWAUG_FUZZ_VOC
#include "fuzz/harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  viewaug::fuzz::Voc(viewaug::fuzz::AsString(data, size));
  return 0;
}
