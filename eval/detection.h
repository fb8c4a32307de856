// One scored detection of one class, as in a VOC "comp3" results file (DESIGN.md, CLI contract).
#pragma once

#include <string>

#include "datasets_manifest/dataset.h"

namespace viewaug::eval {

struct Detection {
  std::string image_id;  // file stem of the image, e.g. "000123"
  double score = 0.0;    // confidence; higher = more confident (only the order matters)
  Box box;               // VOC 1-based inclusive pixel coordinates
};

}  // namespace viewaug::eval
