// COCO run-length encoding of binary masks (pycocotools' maskApi.c, cocodataset.org/#format-data).
//
// A mask of h rows and w columns is read in column-major order (down the first column, then
// the second, ...) and stored as alternating run lengths starting with a run of 0s (0 when the
// first pixel is set). The 2 x 3 mask
//     0 1 1
//     0 0 1     reads column-major 0 0 1 0 1 1, so counts = [2, 1, 1, 2].
// JSON: uncompressed {"counts": [n0, n1, ...], "size": [h, w]} or compressed {"counts":
// "string", "size": [h, w]} (maskApi.c rleToString: each count, from the fourth on as the
// difference to the count two before, in 5-bit groups, low first, with a continuation bit
// 0x20, each + 48).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

namespace viewaug {

struct CocoRle {
  int height = 0, width = 0;
  // Run lengths, column-major, the first a run of 0s. Sum = height * width (an empty
  // (0 x 0) mask has no counts). Every run after the first is > 0.
  std::vector<uint32_t> counts;
  // The number of set pixels (the sum of the odd-position runs).
  int64_t Area() const;
};

// Requires a CV_8UC1 mask (any size, including 0 x 0); a pixel is set when non-zero.
// Ensures DecodeRle(EncodeRle(m)) == (m != 0) * 255.
CocoRle EncodeRle(const cv::Mat& mask);
// A CV_8UC1 mask of rle.height x rle.width, 255 where set, 0 elsewhere. Throws InputError when
// the counts do not sum to height * width.
cv::Mat DecodeRle(const CocoRle& rle);

// {"counts": [...], "size": [h, w]} (uncompressed, the default) or the compressed string form.
nlohmann::json RleToJson(const CocoRle& rle, bool compressed = false);
// Reads either form. `where` names the source in InputError messages ("FILE: annotation 7").
// Checks: "size" is [h, w] of non-negative integers, counts are non-negative integers (or a
// valid compressed string) summing to h * w.
CocoRle RleFromJson(const nlohmann::json& j, const std::string& where);

// The compressed counts string (maskApi.c rleToString / rleFrString).
std::string RleCountsToString(const std::vector<uint32_t>& counts);
// Throws InputError (prefixed with `where`) for a malformed string.
std::vector<uint32_t> RleCountsFromString(const std::string& s, const std::string& where);

}  // namespace viewaug
