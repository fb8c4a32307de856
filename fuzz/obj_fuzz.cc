// libFuzzer target: OBJ + MTL import (fuzz/harness.h). Seeds: fuzz/corpus/obj/. Run: scripts/fuzz.sh SECONDS obj
#define VIEWAUG_FUZZ_MESH
#include "fuzz/harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  viewaug::fuzz::Obj(viewaug::fuzz::AsString(data, size));
  return 0;
}
