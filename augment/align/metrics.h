// Alignment quality against a ground-truth alignment (Rematas et al. 2016, Sec. 6.3 "Metrics"):
//  - mask IoU of the two rendered silhouettes;
//  - normal-aware IoU: "agreeing pixels are not counted as 1, but as the dot product of the
//    underlying screen space normals": sum over pixels covered by both of max(0, n_a . n_b)
//    (camera-space unit shading normals; a negative dot product counts 0) divided by the number
//    of pixels covered by either. It is <= the mask IoU, with equality iff the normals agree;
//  - novel-view difference: "1 - the normalised L2 difference in rgb values between a novel
//    view-synthesis result image when using A and when using B, divided by the union of the
//    pixels that the novel views cover. To produce the novel views, we apply projective
//    texturing to both A and B and then rotate them 10 degrees in the y axis". Each alignment's
//    shape is turned by `rotation_deg` about its own vertical axis (world +Z of the viewbench
//    frame, the paper's y-up "y axis") through its box centre, seen by its own photo camera,
//    and its pixels are copied from the photo along the flow (augment/render/flow.h,
//    z-buffer visibility; pixels without a visible source stay black). With U the pixels
//    either novel view covers and a, b the two images (0..255 per channel),
//        novel_view = 1 - sqrt( sum_{x in U} |a(x) - b(x)|^2 / (3 * 255^2 * |U|) ),
//    1 for identical alignments, 0 for opposite colours everywhere.
// The renders are at the cameras' size (the photo's), AO off, no shading.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "augment/mesh/mesh.h"
#include "core/camera.h"

namespace viewaug {

// A shape placed in a photo: object frame -> world by diag(scale) * parts[j] (see
// augment/render/scene.h), seen by `camera` (photo size).
struct PlacedShape {
  const Mesh* mesh = nullptr;
  Camera camera;
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  std::vector<Eigen::Matrix4d> parts;  // empty = identity; else one per part of the mesh
};

struct AlignmentScores {
  double iou = 0;         // mask IoU
  double normal_iou = 0;  // normal-aware IoU
  double novel_view = 0;  // novel-view similarity (1 = identical novel views)
};

// Requires both cameras to have the photo's size and non-null meshes; photo BGR 8-bit.
// rotation_deg is the novel view's turn (the paper: 10). When neither shape covers a pixel all
// three are 0.
AlignmentScores CompareAlignments(const PlacedShape& truth, const PlacedShape& found,
                                  const cv::Mat& photo, double rotation_deg = 10.0);

}  // namespace viewaug
