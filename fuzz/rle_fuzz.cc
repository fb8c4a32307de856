// libFuzzer target: COCO RLE JSON and index mask PNGs (fuzz/harness.h). Seeds: fuzz/corpus/rle/. Run: scripts/fuzz.sh SECONDS rle
#define VIEWAUG_FUZZ_VOC
#include "fuzz/harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  viewaug::fuzz::Rle(viewaug::fuzz::AsString(data, size));
  return 0;
}
