// FHOG: the 31-channel HOG variant of Felzenszwalb, Girshick, McAllester and Ramanan,
// "Object Detection with Discriminatively Trained Part-Based Models", PAMI 32(9) 2010, Sec. 6
// (features.cc of voc-release5), laid out and computed exactly like dlib 19.24's
// dlib::extract_fhog_features (image_transforms/fhog.h) with its default padding arguments
// (filter_rows_padding = filter_cols_padding = 1). tests/features/fhog_test.cc compares the two
// cell by cell at run time.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace viewaug {

// Channels of one FHOG cell (dlib's order, which is also voc-release5's first 31):
//   [0, 18)  contrast-sensitive orientations: channel o holds gradients whose direction
//            (gx, gy) = (I(x+1,y) - I(x-1,y), I(x,y+1) - I(x,y-1)), y pointing down, is
//            nearest to the angle o * 20 degrees (0 = +x, 90 = +y i.e. down in the image);
//   [18, 27) contrast-insensitive orientations: channel 18 + o sums bins o and o + 9
//            (directions o * 20 and o * 20 + 180 degrees);
//   27..30   texture (gradient energy) of the four 2x2-cell normalisation blocks that contain
//            the cell, in dlib's order: 27 = block towards bottom-right (cells (r..r+1, c..c+1)),
//            28 = top-right (r-1..r, c..c+1), 29 = bottom-left (r..r+1, c-1..c), 30 = top-left.
// Every orientation value is 0.5 * sum over the 4 blocks of min(h / ||block||, 0.2) (the
// truncation at 0.2 of the paper); the texture values are 0.2357 * sum over the 18
// contrast-sensitive bins of min(h / ||block||, 0.2) for their block.
inline constexpr int kFhogChannels = 31;
// Channel index of the optional 32nd "truncation" (boundary occlusion) channel of
// voc-release5 pyramids, see PyramidOptions::truncation_channel.
inline constexpr int kFhogTruncationChannel = 31;

// A rows x cols grid of cells with `channels` floats each, contiguous and cell-major:
// value(r, c, k) = data[(r * cols + c) * channels + k]. channels is kFhogChannels (31) except
// for pyramid levels built with PyramidOptions::truncation_channel (32). An empty map (rows or
// cols 0) is what a too-small image gives, as in dlib. `data` is already the flattened form: a
// filter of h x w cells stored the same way is correlated at (r, c) by h contiguous dot products
// of length w * channels, the i-th starting at cell(r + i, c); no copy is needed.
struct FhogMap {
  int rows = 0;
  int cols = 0;
  int channels = kFhogChannels;
  std::vector<float> data;

  FhogMap() = default;
  // Ensures: a rows x cols x channels map of zeros.
  FhogMap(int rows, int cols, int channels = kFhogChannels);

  bool empty() const { return rows == 0 || cols == 0; }
  float* cell(int r, int c) { return data.data() + (static_cast<size_t>(r) * cols + c) * channels; }
  const float* cell(int r, int c) const {
    return data.data() + (static_cast<size_t>(r) * cols + c) * channels;
  }
  float& at(int r, int c, int k) { return cell(r, c)[k]; }
  float at(int r, int c, int k) const { return cell(r, c)[k]; }
  // Floats per map row (cols * channels): the stride a convolution walks down by.
  size_t row_stride() const { return static_cast<size_t>(cols) * channels; }
};

// Computes the FHOG map of `image` with square cells of `cell_size` pixels.
// Requires: image of type CV_8UC1, CV_8UC3 (BGR), CV_32FC1 or CV_32FC3 (BGR; values on the
// 0..255 scale: the normalisation has dlib's eps = 1e-4 in it, so the scale matters a little);
// cell_size >= 2 (dlib's special cell_size == 1 algorithm is not implemented). Otherwise throws
// InputError.
// Ensures (= dlib::extract_fhog_features(img, hog, cell_size) with array2d<matrix<float,31,1>>):
//  - cells_r = int(image.rows / cell_size + 0.5), cells_c likewise (rounded, so a partial last
//    cell of at least half a cell counts); the map is (cells_r - 2) x (cells_c - 2): the outer
//    ring of cells, which lacks a full normalisation neighbourhood, is dropped. Map cell (r, c)
//    is histogram cell (r + 1, c + 1), i.e. pixels [(c+1)*cell_size, (c+2)*cell_size) in x.
//    Empty (0 x 0) when cells_r < 3 or cells_c < 3.
//  - gradients are central differences at pixels 1 <= x < min(cells_c*cell_size, cols) - 1
//    (likewise y); each votes its magnitude into its orientation bin of the 4 nearest cell
//    centres with bilinear weights (cell centres at ((j + 0.5) * cell_size - 0.5)).
//  - colour: per pixel the channel with the largest gradient magnitude is used; ties are broken
//    as dlib does (which differs between its 8-wide SIMD columns and its scalar tail columns).
//  - float images are used at full precision (dlib would truncate them to int); an integer-valued
//    float image gives the same map as its 8-bit copy.
//  - deterministic: the same result for any thread count (rows are split among threads, every
//    output value is summed in a fixed order).
FhogMap ComputeFhog(const cv::Mat& image, int cell_size = 8);

// Mirrors a map left/right: out(r, c) = permuted in(r, cols - 1 - c), with orientation bin o
// (angle 20 o) -> (9 - o) mod 18 (angle 180 - 20 o), insensitive bin o -> (9 - o) mod 9, texture
// 27 <-> 29 and 28 <-> 30; a truncation channel is copied. This is what DPM's mirrored components
// need (voc-release5 flipfeat.m).
// Exactness (tested): FlipFhog(ComputeFhog(I)) == ComputeFhog(flip(I)) up to float rounding
// when image.cols is a multiple of cell_size (otherwise the cell grid, anchored at x = 0, is not
// symmetric) and no pixel has a gradient exactly on an orientation-bin boundary. The one such
// boundary that integer images hit often is the vertical direction (gx == 0, gy != 0): it ties
// bins 4 and 5 (13 and 14), dlib keeps the first, and the mirror then keeps the first too instead
// of the mirrored bin. Colour images can also differ where two channels tie in magnitude.
FhogMap FlipFhog(const FhogMap& map);

// How BuildPyramid scales the image between levels (every factor is in [0.5, 1)).
enum class PyramidResize {
  kArea,    // cv::INTER_AREA: area averaging, as voc-release5's resize; slow for ratios that
            // are not integers (most levels: 3.5 of the 9 ms of an interval-3 pyramid of a
            // 500x375 image)
  kLinear,  // cv::INTER_LINEAR: 2 taps per axis, which cover a footprint of 1 to 2 pixels as
            // well as area averaging does for these factors; about 10x faster
};

// Options of a voc-release5 style feature pyramid (featpyramid.m).
struct PyramidOptions {
  int cell_size = 8;      // root-level cell size in pixels (voc's sbin); must be even, >= 4
  int interval = 10;      // levels per octave (voc's interval), >= 1
  int pad_x = 0;          // zero cells added left and right of every level (>= 0)
  int pad_y = 0;          // zero cells added above and below every level (>= 0)
  // Root levels are kept while min(image side * scale) >= min_level_cells * cell_size
  // (voc-release5: max_scale = 1 + floor(log(min side / (5 sbin)) / log(2^(1/interval)))).
  int min_level_cells = 5;
  // false: every level has 31 channels and padded cells are all zero.
  // true: a 32nd channel (kFhogTruncationChannel) is 1 in padded cells and 0 inside, as
  // voc-release5's boundary-occlusion feature (which it sets in pad + 1 cells, because its own
  // feature maps lack the dropped outer ring; here exactly the pad cells get it).
  bool truncation_channel = false;
  PyramidResize resize = PyramidResize::kArea;
  // Levels below first_level get their geometry (scale, sizes) but no features (an empty
  // map): for a caller that only needs roots at levels >= first_level + interval, such as the
  // latent positives of training, where the finest levels cannot overlap a box enough. The
  // levels that are computed are the same as with first_level = 0.
  int first_level = 0;

  bool Check(std::string* why) const;
};

// One pyramid level. Cell (r, c) of `map` covers input-image pixels
//   x in [CellX(c), CellX(c + 1)),  y in [CellY(r), CellY(r + 1))
// with CellX(c) = (c - pad_x + 1) * cell_size / scale (the +1 is the dropped outer ring).
struct FhogLevel {
  FhogMap map;
  double scale = 1;     // nominal scale of the level relative to the input (cells of cell_size px)
  int cell_size = 8;    // PyramidOptions::cell_size
  int pad_x = 0, pad_y = 0;
  // The scaled image the FHOG was computed on (its size after rounding) and the cell size used
  // on it: cell_size / 2 for the first octave (voc's "2x" levels), cell_size otherwise.
  cv::Size image_size;
  int computed_cell_size = 8;

  double CellX(double c) const { return (c - pad_x + 1) * cell_size / scale; }
  double CellY(double r) const { return (r - pad_y + 1) * cell_size / scale; }
};

// levels[l].scale = 2^(1 - l / interval). Levels [0, interval) are the first octave at twice the
// input resolution (FHOG with cell_size / 2 on the image scaled by 2^(-l/interval), which is what
// voc-release5 does instead of upsampling); levels [interval, size) are the root levels. A DPM
// part filter of a root at level l is evaluated on level l - interval (twice the resolution).
struct FhogPyramid {
  std::vector<FhogLevel> levels;
  int interval = 10;
  cv::Size image_size;  // of the input image
  int num_levels() const { return static_cast<int>(levels.size()); }
};

// Builds the pyramid of `image` (types as ComputeFhog). Scaled images are made with cv::resize
// INTER_AREA (voc-release5 uses its own resize.cc; the values differ slightly). As in
// featpyramid.m, the image is resized once per level of the first root octave and each later
// octave halves the previous one. Levels are computed in parallel; the result does not depend
// on the thread count. Throws InputError when the options fail Check or the image type is wrong.
FhogPyramid BuildPyramid(const cv::Mat& image, const PyramidOptions& options);

// Adds `pad_y` rows and `pad_x` columns of zero cells on each side (with a truncation channel
// set to 1 in them when `truncation_channel`). Requires map.channels == kFhogChannels.
FhogMap PadFhog(const FhogMap& map, int pad_x, int pad_y, bool truncation_channel);

// A CV_8UC1 glyph picture for debugging (dlib's draw_fhog): every cell becomes a cell_px square
// in which, for each of the 9 undirected orientations o, a line through the centre perpendicular
// to the gradient direction o * 20 degrees (i.e. along the edge) is drawn with intensity
// h[o] + h[o + 9] + h[18 + o]; the picture is scaled so that mean + 4 std maps to 255.
// Requires cell_px >= 3. An empty map gives an empty Mat.
cv::Mat VisualizeFhog(const FhogMap& map, int cell_px = 16);

// Upper bounds of the FHOG channel values (fhog.cc: every normalised value is min(h, n) 0.1 / n
// <= 0.1; orientation channels sum 4 of them, texture channels 0.4714 x 18 of them; the
// truncation channel is 0 or 1), with a small margin for rounding; no value is negative. Used for
// score upper bounds (ComponentScoreUpperBound, the cascade's part_upper).
float FhogChannelUpperBound(int channel);

}  // namespace viewaug
