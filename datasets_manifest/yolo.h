// YOLO (Darknet / Ultralytics) detection labels from in-memory VOC records.
//
// One text file per image, labels/<id>.txt, one object a line: "class cx cy w h", class the
// 0-based index into the names list, the rest normalised by the image size. With the VOC
// +1 convention (see coco.h): w = (xmax - xmin + 1) / W, h = (ymax - ymin + 1) / H,
// cx = (xmin - 1 + (xmax - xmin + 1) / 2) / W = (xmin + xmax - 1) / (2 W), and likewise cy.
// Numbers are printed as the shortest text that parses back to the same double.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "datasets_manifest/dataset.h"

namespace viewaug {

namespace fs = std::filesystem;

struct YoloOptions {
  // Class names, index = class id. Empty (default): ClassNames(records) (sorted).
  std::vector<std::string> classes;
  bool skip_difficult = false;  // leave out difficult objects (default: keep them)
  // Image folder written into data.yaml's "train" entry, relative to the output folder
  // (default "images"); the caller puts or links the images there.
  std::string images_dir = "images";
  bool Check(std::string* why) const;
};

// The label file text of one record ("" for an image without objects).
// Requires every object's class to be in `classes`; throws InputError otherwise.
std::string YoloLabels(const ImageRecord& record, const std::vector<std::string>& classes,
                       bool skip_difficult = false);

// Writes OUT/labels/<id>.txt for every record (an empty file for images without objects),
// OUT/classes.txt (one name a line) and OUT/data.yaml (path, train, val, nc, names).
void WriteYolo(const fs::path& out_dir, const std::vector<ImageRecord>& records,
               const YoloOptions& options = {});

}  // namespace viewaug
