// Contact sheets: a grid of thumbnails with their boxes drawn, for a quick look at a dataset.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "datasets_manifest/dataset.h"

namespace viewaug {

struct ContactSheetOptions {
  int columns = 6;
  int thumb_width = 200;  // pixels; height follows each image's aspect ratio (rows align to the tallest)
  bool draw_boxes = true;
  bool draw_labels = true;  // image id and, at each object's box, its azimuth / elevation when known
};

// Tiles the images of `records` (read from images_dir/filename) into one BGR image, row-major.
// Requires: every record's image exists (ReadImage's errors otherwise).
cv::Mat MakeContactSheet(const std::vector<ImageRecord>& records, const std::filesystem::path& images_dir,
                         const ContactSheetOptions& options = {});

// The same with each record's image at its own path (records and paths of equal length), for
// sheets mixing datasets (e.g. a source photo beside its synthesized views).
cv::Mat MakeContactSheet(const std::vector<ImageRecord>& records, const std::vector<std::filesystem::path>& paths,
                         const ContactSheetOptions& options = {});

}  // namespace viewaug
