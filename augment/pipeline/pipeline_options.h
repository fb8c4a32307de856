// Options of the augmentation job: view sampling, compositing, source selection, output
// (the manifest's "views", "composite", "sources" and "output" sections).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/options.h"

namespace viewaug {

// How novel views are drawn (view_sampling.h): a regular grid, uniformly at random, or
// preferring the views the dataset has few of.
enum class ViewStrategy { kGrid, kRandom, kRare };
template <>
struct EnumNames<ViewStrategy> {
  static constexpr std::array<std::pair<ViewStrategy, const char*>, 3> kTable{
      {{ViewStrategy::kGrid, "grid"}, {ViewStrategy::kRandom, "random"}, {ViewStrategy::kRare, "rare"}}};
};

// "views": where on the viewing sphere novel views are sampled.
struct ViewSamplingOptions : Checkable<ViewSamplingOptions> {
  ViewStrategy strategy = ViewStrategy::kRandom;  // grid | random | rare
  int count = 28;                    // views per object (the paper: 28)
  Range azimuth = {0.0, 360.0};      // degrees
  Range elevation = {0.0, 60.0};     // degrees, each in [-90, 90]
  Range distance_scale = {1.0, 1.0}; // multiplies the source view's distance
  Range roll = {0.0, 0.0};           // degrees
  std::optional<Range> focal_mm;     // absent = keep the source view's focal length
  int azimuth_bins = 12;             // histogram bins for "rare" (and dataset-info)
  int elevation_bins = 6;
  std::vector<OptionError> Errors() const;
};

// How a synthesized view becomes a training image: the whole resynthesized frame, the view
// pasted over the photo with the source object inpainted away, or pasted over a negative image.
enum class CompositeMode { kResynthesized, kPasteInpainted, kPasteNegative };
template <>
struct EnumNames<CompositeMode> {
  static constexpr std::array<std::pair<CompositeMode, const char*>, 3> kTable{
      {{CompositeMode::kResynthesized, "resynthesized"}, {CompositeMode::kPasteInpainted, "paste-inpainted"},
       {CompositeMode::kPasteNegative, "paste-negative"}}};
};

// "composite": how a synthesized object becomes a training image.
struct CompositeOptions : Checkable<CompositeOptions> {
  CompositeMode mode = CompositeMode::kResynthesized;  // resynthesized | paste-inpainted | paste-negative
  double soft_edge_px = 1.5;           // alpha feathering of pasted objects
  bool allow_border_cut = false;       // may the object leave the image?
  int jpeg_quality = 95;
  // The other annotated instances of the source photo keep their annotations in every
  // synthetic image (paste-inpainted, and resynthesized frames, which are pasted too when the
  // photo holds other instances). Where the new object covers part of one, its visible box and
  // share are recomputed from its mask (SegmentationObject, else its box) and it is marked by
  // the viewbench/VOC rules below; it is dropped (reason in provenance) when fewer visible
  // pixels than drop_below_px remain (VOC annotators do not see such objects).
  double occluded_below = 0.85;   // visible share below this: <occluded>1
  double difficult_below = 0.30;  // visible share below this: <difficult>1
  int difficult_min_height = 24;  // visible box lower than this (px): <difficult>1 (the synthesized object's too)
  int drop_below_px = 150;        // fewer visible pixels: the instance is dropped
  std::vector<OptionError> Errors() const;
};

// "sources": which annotated objects are synthesis sources (every object of a manifest class
// in sets.augment that passes these rules).
struct SourceOptions : Checkable<SourceOptions> {
  bool skip_difficult = true;  // VOC-difficult objects are never sources
  // Minimum visible share of a source object: 1 for objects not marked occluded; for occluded
  // ones, with an instance mask, its mask pixels over the in-frame pixels of its aligned model's
  // render (at most 1), without one, occluded_share.
  double min_visible = 0.7;
  double occluded_share = 0.5;  // visible share assumed for an <occluded> object without a mask
  bool truncated = false;       // also synthesize from objects cut by the image border
  std::vector<OptionError> Errors() const;
};

// "output": where and how results are written.
struct OutputOptions : Checkable<OutputOptions> {
  std::string dir = "viewaug-out";          // relative to the manifest's folder
  std::vector<std::string> formats = {"voc"};  // any of voc, coco, yolo, pascal3d (PASCAL3D/Annotations/<cls>_pascal/*.mat)
  bool provenance = true;                   // one JSON per synthetic image
  bool contact_sheet = true;                // a PNG of a sample of the output
  std::string synth_set = "synth";          // name of the synthesized image set
  std::vector<OptionError> Errors() const;
};

}  // namespace viewaug
