// PASCAL VOC layout: reading and writing annotations (Annotations/ID.xml), image sets
// (ImageSets/Main/SET.txt and CLS_SET.txt) and instance masks (SegmentationObject/ID.png).
//
// Follows the VOC devkit (VOCdevkit/VOCcode: PASreadrecord.m, VOCwritexml.m): 1-based
// inclusive box coordinates, folder layout ROOT/{Annotations, JPEGImages, ImageSets/Main,
// SegmentationObject}. viewbench-cars' extra <viewpoint> and <shape> per <object> are read and
// written too (shared/benchmarks/viewbench-cars/README.md).
//
// Every reader throws InputError for malformed input, with a message "FILE: problem" that
// names the element or the line (never crashes, never returns half a record).
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "datasets_manifest/dataset.h"

namespace viewaug {

namespace fs = std::filesystem;

struct VocReadOptions {
  // Reject boxes that leave the image: xmin < 1, ymin < 1, xmax > width, ymax > height
  // (VOC's boxes always lie inside). Default true. Ordering (xmax >= xmin, ymax >= ymin) and
  // finiteness are always checked.
  bool check_box_bounds = true;
  bool Check(std::string* why) const { return true; }
};

// Reads one annotation file. The record's id is the file's stem.
// Required elements: <filename>, <size><width>/<height> (positive integers), per <object>
// <name> and <bndbox><xmin>/<ymin>/<xmax>/<ymax> (finite numbers; fractional values, found in
// some VOC2012 files, are kept). Optional, with defaults: <size><depth> (3), <segmented> (0),
// <pose> ("Unspecified"), <truncated>/<difficult>/<occluded> (0; must be 0 or 1).
// <viewpoint>, when present, requires <azimuth>, <elevation> (in [-90, 90]), <distance> (> 0)
// and <focal_mm> (> 0); <roll>, <shift_x>, <shift_y> default to 0. <shape>, when present,
// requires <model>; <stretch> ("sx sy sz", each > 0) defaults to "1 1 1".
// Throws InputError: "PATH: XML does not parse at offset N (line L, column C): REASON",
// "PATH: object K (NAME): <bndbox>/<xmin> is missing", "... 'abc' is not a finite number",
// "... box x 0..120 leaves the image (xmin < 1)", "... xmax 50 < xmin 60", ...
ImageRecord ReadVocAnnotation(const fs::path& xml, const VocReadOptions& options = {});

// Parses annotation XML held in memory; `source` names it in error messages.
ImageRecord ParseVocAnnotation(const std::string& xml_text, const std::string& source,
                               const std::string& id, const VocReadOptions& options = {});

// An image's instance index mask, as VOC's SegmentationObject: CV_8UC1 of record.height x
// record.width, value k (1-based) = the k-th object of record.objects, 0 = background,
// 255 = void (unlabelled border or "don't care"); an empty Mat = no mask for that image.
// Writers call it once per record, in record order, from the calling thread.
using InstanceMaskFn = std::function<cv::Mat(const ImageRecord&)>;

// Throws InputError "image ID: index mask ..." unless `mask` is CV_8UC1 of the record's
// size with every value in {0, 1..record.objects.size(), 255}. An empty mask passes.
void CheckIndexMask(const cv::Mat& mask, const ImageRecord& record);

// An InstanceMaskFn reading ROOT/SegmentationObject/<id>.png (ReadIndexMask) when that file
// exists, else returning an empty Mat. The masks are not checked here (the writers do).
InstanceMaskFn SegmentationObjectMasks(const fs::path& root);

struct VocWriteOptions {
  std::string folder = "VOC";          // <folder>
  std::string database = "viewaug";    // <source><database>
  // WriteVocDataset only: each image's instance mask (see InstanceMaskFn). Default: none, and
  // every record's <segmented> is written as it is. When set, a record whose mask is not
  // empty gets SegmentationObject/<id>.png (WriteIndexMask), SegmentationClass/<id>.png
  // (when write_class_masks) and <segmented>1; one without gets <segmented>0; the ids with
  // masks are listed in ImageSets/Segmentation/<set>.txt.
  InstanceMaskFn instance_masks;
  // With instance_masks: also write SegmentationClass/<id>.png, pixel = 1 + the position of
  // the object's class in WriteVocDataset's `classes` (VOC: 1 aeroplane ... 20 tvmonitor),
  // 0 and 255 kept. Default true.
  bool write_class_masks = true;
  bool Check(std::string* why) const { return true; }
};

// The annotation XML of `record` (devkit layout, two-space indent, no XML declaration, as the
// VOC2007 files). Numbers are written with FormatNumber (shortest text that parses back to
// the same double), so ReadVocAnnotation(WriteVocAnnotation(r)) == r exactly for every field,
// except that an empty pose is written as "Unspecified". <viewpoint> and <shape> are written
// only for objects that have them; <occluded> is always written.
std::string VocAnnotationXml(const ImageRecord& record, const VocWriteOptions& options = {});
// Writes VocAnnotationXml(record) atomically to `xml`.
void WriteVocAnnotation(const fs::path& xml, const ImageRecord& record,
                        const VocWriteOptions& options = {});

// ImageSets/Main/<set>.txt: one image id per line (blank lines ignored). Throws InputError
// for a missing file, a line with more than one token ("... line 7: expected one image id,
// found '000123 1'") or an id listed twice.
std::vector<std::string> ReadImageSet(const fs::path& root, const std::string& set);
std::vector<std::string> ReadImageSetFile(const fs::path& path);
// Writes ROOT/ImageSets/Main/<set>.txt, one id a line.
void WriteImageSet(const fs::path& root, const std::string& set,
                   const std::vector<std::string>& ids);

// One line of ImageSets/Main/<cls>_<set>.txt: 1 the image holds a non-difficult object of
// the class, 0 only difficult ones, -1 none.
struct ImageLabel {
  std::string id;
  int label = -1;
};
std::vector<ImageLabel> ReadClassImageSet(const fs::path& root, const std::string& cls,
                                          const std::string& set);
std::vector<ImageLabel> ReadClassImageSetFile(const fs::path& path);
// Writes "ID LABEL" lines in the devkit's "%s %2d" format ("000005 -1", "000007  1").
void WriteClassImageSet(const fs::path& root, const std::string& cls, const std::string& set,
                        const std::vector<ImageLabel>& labels);
// The devkit labels of `cls` for `records` (1 / 0 / -1 as above), in the records' order.
std::vector<ImageLabel> ClassLabels(const std::vector<ImageRecord>& records,
                                    const std::string& cls);

struct VocLoadOptions {
  VocReadOptions read;
  // Also require ROOT/JPEGImages/<filename> to exist (not decoded). Default false.
  bool check_images = false;
  // false: the first bad annotation (in set order) throws InputError, its message followed
  // by "(and N more problems)" when several are bad. true: bad images are left out and their
  // messages listed in VocDataset::problems (DESIGN.md: go on with the next item).
  bool skip_invalid = false;
  bool Check(std::string* why) const { return read.Check(why); }
};

struct VocDataset {
  fs::path root;
  std::string set;
  std::vector<ImageRecord> images;    // in the set file's order
  std::vector<std::string> problems;  // with skip_invalid: one message per image left out

  fs::path ImagePath(const ImageRecord& r) const { return root / "JPEGImages" / r.filename; }
  fs::path AnnotationPath(const std::string& id) const {
    return root / "Annotations" / (id + ".xml");
  }
  fs::path SegmentationPath(const std::string& id) const {
    return root / "SegmentationObject" / (id + ".png");
  }
};

// Loads every image of ROOT/ImageSets/Main/<set>.txt, reading the XMLs in parallel
// (viewaug::ParallelFor); the result and the error reported do not depend on the thread count.
// An id without ROOT/Annotations/<id>.xml is an error ("SETFILE line N: image id 'X' has no
// annotation ROOT/Annotations/X.xml").
VocDataset LoadVocDataset(const fs::path& root, const std::string& set,
                          const VocLoadOptions& options = {});

// Writes a whole dataset: Annotations/<id>.xml for each record, ImageSets/Main/<set>.txt and
// <cls>_<set>.txt for each class in `classes` (ClassLabels), and the masks of
// options.instance_masks (see VocWriteOptions). Images are not copied. Throws InputError for
// a mask that fails CheckIndexMask, or (class masks) an object class not in `classes`.
void WriteVocDataset(const fs::path& root, const std::string& set,
                     const std::vector<ImageRecord>& records,
                     const std::vector<std::string>& classes,
                     const VocWriteOptions& options = {});

// Reads an index mask (SegmentationObject/ or SegmentationClass/ PNG) as CV_8UC1 holding the
// palette *indices*, not colours: VOC: 0 background, k = k-th object (or class k), 255 = void
// border; viewbench-cars: 1 = the car, 0 = rest. OpenCV expands palette PNGs to BGR colours
// and palettes may repeat colours (viewbench's has index 0 and 2.. all black), so the colours
// cannot be mapped back; instead the PLTE chunk is replaced in memory by the palette
// i -> (i, 0, 0) before decoding, which makes the red channel equal to the index. 8-bit
// grayscale PNGs are returned as they are. Throws InputError for a file that is not a PNG, a
// corrupt PNG, or a colour (RGB) PNG.
cv::Mat ReadIndexMask(const fs::path& png);

// Writes `index_mask` (CV_8UC1, any values) atomically as an 8-bit palette PNG with the VOC
// colormap (VocColor: 0 black, 1 (128, 0, 0), 2 (0, 128, 0), ..., 255 = void (224, 224, 192)),
// as VOC's SegmentationObject/ and SegmentationClass/ files, so that ReadIndexMask returns
// the same indices. The bytes depend on the mask only (fixed zlib level, no time chunk).
void WriteIndexMask(const fs::path& png, const cv::Mat& index_mask);
// The PNG file bytes WriteIndexMask writes.
std::string EncodeIndexMaskPng(const cv::Mat& index_mask);
// The VOC colormap colour (R, G, B) of a palette index (VOCdevkit VOClabelcolormap.m).
cv::Vec3b VocColor(int index);

// A class index mask from an instance index mask: instance k -> 1 + position of
// record.objects[k - 1].name in `classes`; 0 and 255 kept. Requires CheckIndexMask to pass;
// throws InputError for a class not in `classes`.
cv::Mat ClassMaskFromInstances(const cv::Mat& index_mask, const ImageRecord& record,
                               const std::vector<std::string>& classes);

// The binary mask (255 inside, 0 outside) of instance `index` (>= 1) of an index mask.
cv::Mat InstanceMask(const cv::Mat& index_mask, int index);

}  // namespace viewaug
