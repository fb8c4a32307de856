// The annotated instances of a source photo, and what becomes of them in a synthetic image made
// from that photo (issue #18: several objects per photo, overlapping, cut by the border).
//
// A synthetic image of composite.mode "paste-inpainted" is the photo with the source object
// inpainted away and its novel view pasted on top. Every *other* annotated instance is still in
// the picture, so it keeps its annotation; where the pasted object covers part of it, its
// visible box and visible share are recomputed from its mask and its flags follow the
// viewbench / VOC rules (CompositeOptions: occluded_below, difficult_below,
// difficult_min_height); an instance with fewer than drop_below_px visible pixels is dropped.
// The inpainting never erases another instance: its pixels are kept (and counted).
//
// Masks: the dataset's SegmentationObject/<id>.png (value k = the k-th <object>, 1-based) where
// it exists, else each object's box (an over-estimate: the box also holds background).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "datasets_manifest/dataset.h"
#include "augment/pipeline/pipeline_options.h"

namespace viewaug {

struct InstanceMasks {
  std::vector<cv::Mat> masks;  // per record object: CV_8U photo-sized, 255 on the object
  bool segmented = false;      // masks come from SegmentationObject (else from the boxes)
  bool empty() const { return masks.empty(); }
};

// The instance masks of `record` (width x height): from `segmentation_png` when that file
// exists (a VOC SegmentationObject index PNG of the record's size; throws InputError naming it
// when it is not, or when it lacks an object's index), else the objects' boxes.
// An object whose index has no pixel in the PNG gets an empty (all-zero) mask.
InstanceMasks LoadInstanceMasks(const std::filesystem::path& segmentation_png, const ImageRecord& record);

// The union (255) of the masks of every object except `k` (the pixels a query for object k must
// not claim: alignment's exclude mask).
cv::Mat OtherInstancesMask(const InstanceMasks& masks, int k);

// Whether object k of `record` may be a synthesis source before it is aligned (sources.*).
// Returns "" when it may, else the reason ("difficult", "truncated", "occluded").
std::string SourceExclusion(const Object& object, const SourceOptions& options);

// The visible share of a source object once aligned: 1 for objects not marked <occluded>;
// for occluded ones, with segmentation masks, min(1, |mask_k| / |render|) (render = the aligned
// model's silhouette in the photo, which has no occluders; 0 when it is empty), without,
// options.occluded_share.
double SourceVisibleShare(const InstanceMasks& masks, int k, const Object& object, const cv::Mat& render_mask255,
                          const SourceOptions& options);

// The region to inpaint to remove source object k: the dilated union of `render_mask255` (the
// aligned model) and k's own segmentation mask, minus every other instance's mask.
// *kept_px (optional) = pixels of the dilated region kept because they belong to another instance.
cv::Mat SourceInpaintRegion(const InstanceMasks& masks, int k, const cv::Mat& render_mask255, int dilate_px,
                            int64_t* kept_px = nullptr);

// The other instances of a synthetic image.
struct ComposedInstances {
  std::vector<Object> objects;      // the surviving instances, original order, boxes/flags updated
  std::vector<int> source_index;    // their index in the source record
  std::vector<cv::Mat> visible;     // their visible masks (CV_8U 255) in the synthetic image
  nlohmann::json report = nlohmann::json::array();  // per other instance: index, class, visible_px, share, kept/dropped + reason
};

// The other instances of `record` (every object but `source_k`) once `pasted_mask255` (the
// novel view's coverage, on top of everything) is composited over the photo. Requires masks of
// the record's size. Ensures: each surviving object's box is the tight box (1-based VOC) of its
// visible mask; occluded/difficult set (never cleared) by the rules of `options` for instances
// the paste covers; pose, truncated, viewpoint, shape unchanged.
ComposedInstances ComposeOtherInstances(const ImageRecord& record, int source_k, const InstanceMasks& masks,
                                        const cv::Mat& pasted_mask255, const CompositeOptions& options,
                                        const SourceOptions& sources);

// The SegmentationObject index mask of a synthetic image: 1 = the synthesized object, then
// 2.. = the surviving other instances (visible masks) in order. Instances whose masks came from
// boxes are written as 255 (VOC's "void": not a known segmentation) instead of their index.
cv::Mat SyntheticIndexMask(const cv::Mat& pasted_mask255, const ComposedInstances& others, bool segmented);

// The tight VOC box (1-based inclusive) of a non-empty 0/255 mask.
Box TightBox(const cv::Mat& mask255);

}  // namespace viewaug
