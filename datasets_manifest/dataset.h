// The in-memory annotated dataset shared by the readers and writers (PASCAL VOC, COCO, YOLO,
// Pascal3D+), the augmentation pipeline, the detector trainer and the AP harness.
//
// Boxes are stored as in PASCAL VOC: 1-based inclusive pixel coordinates (xmin, ymin, xmax,
// ymax), so a box covering 0-based pixel columns 100..401 is xmin = 101, xmax = 402, and its
// width is xmax - xmin + 1 (the devkit's "+1" convention).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/camera.h"

namespace viewaug {

struct Box {
  double xmin = 0, ymin = 0, xmax = 0, ymax = 0;  // 1-based inclusive (VOC)
  double Width() const { return xmax - xmin + 1; }
  double Height() const { return ymax - ymin + 1; }
  double Area() const { return Width() * Height(); }
};

// Intersection over union with VOC's +1 convention (VOCevaldet); 0 when disjoint.
double BoxOverlap(const Box& a, const Box& b);

// The VOC <pose> word for an azimuth in the viewbench convention (0 front, 90 left side):
// Frontal [315, 45), Left [45, 135), Rear [135, 225), Right [225, 315).
std::string PoseFromAzimuth(double azimuth_deg);

// The ground-truth alignment of a photographed object (viewbench-cars' <shape>).
struct ShapeRef {
  std::string model;                                     // e.g. "sh3d:Scopia/van"
  Eigen::Vector3d stretch = Eigen::Vector3d::Ones();     // scale along object x, y, z
};

struct Object {
  std::string name;        // class, e.g. "car"
  std::string pose;        // VOC pose ("Left", "Frontal", "Unspecified", ...)
  bool truncated = false;
  bool difficult = false;
  bool occluded = false;
  Box box;
  std::optional<ViewParams> viewpoint;  // viewbench / Pascal3D+ / synthesized views
  std::optional<ShapeRef> shape;
};

struct ImageRecord {
  std::string id;          // file stem, e.g. "000123"
  std::string filename;    // e.g. "000123.jpg" (relative to JPEGImages/)
  int width = 0, height = 0, depth = 3;
  bool segmented = false;
  std::vector<Object> objects;
};

}  // namespace viewaug
