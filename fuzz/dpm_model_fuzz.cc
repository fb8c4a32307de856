// libFuzzer target: the DPM model reader (fuzz/harness.h). Seeds: fuzz/corpus/dpm_model/. Run: scripts/fuzz.sh SECONDS dpm_model
#define VIEWAUG_FUZZ_DPM
#include "fuzz/harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  viewaug::fuzz::DpmModelFile(viewaug::fuzz::AsString(data, size));
  return 0;
}
