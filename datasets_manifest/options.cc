#include "datasets_manifest/options.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include "core/error.h"

namespace viewaug {
namespace {

std::string Num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// Collects rule violations with uniform wording.
class Rules {
 public:
  explicit Rules(std::vector<OptionError>* out) : out_(out) {}
  void Fail(const std::string& field, const std::string& message) { out_->push_back({field, message}); }
  void AtLeast(const std::string& f, double v, double lo, const char* unit = nullptr) {
    if (!(v >= lo)) Fail(f, Str(Num(v), " is below ", Num(lo), Unit(unit)));
  }
  void Above(const std::string& f, double v, double lo, const char* unit = nullptr) {
    if (!(v > lo)) Fail(f, Str(Num(v), " must be greater than ", Num(lo), Unit(unit)));
  }
  void AtMost(const std::string& f, double v, double hi, const char* unit = nullptr) {
    if (!(v <= hi)) Fail(f, Str(Num(v), " is above ", Num(hi), Unit(unit)));
  }
  void Within(const std::string& f, double v, double lo, double hi, const char* unit = nullptr) {
    if (!std::isfinite(v)) return Fail(f, Str(Num(v), " is not a finite number"));
    AtLeast(f, v, lo, unit);
    AtMost(f, v, hi, unit);
  }
  // A [lo, hi] pair: each end within [min, max], lo <= hi.
  void Interval(const std::string& f, const Range& r, double min, double max, const char* unit) {
    Within(f + "/0", r[0], min, max, unit);
    Within(f + "/1", r[1], min, max, unit);
    if (r[0] > r[1]) Fail(f, Str("lower end ", Num(r[0]), " is above upper end ", Num(r[1])));
  }
  void OneOf(const std::string& f, const std::string& v, std::initializer_list<const char*> allowed) {
    std::string list;
    for (const char* a : allowed) {
      if (v == a) return;
      list += Str(list.empty() ? "" : ", ", a);
    }
    Fail(f, Str("\"", v, "\" is not one of: ", list));
  }

 private:
  static std::string Unit(const char* u) { return u ? Str(" (", u, ")") : std::string(); }
  std::vector<OptionError>* out_;
};

template <typename T>
void Nested(std::vector<OptionError>* out, const std::string& prefix, const T& sub) {
  for (auto e : sub.Errors()) out->push_back({prefix + "/" + e.field, e.message});
}

}  // namespace

std::vector<OptionError> RenderSettings::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Within("envmap_rotation", envmap_rotation, -360, 360, "degrees");
  r.Within("ao_samples", ao_samples, 0, 1024, "rays per pixel");
  return e;
}

std::vector<OptionError> AlignmentOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.OneOf("source", source, {"align", "annotation"});
  r.Within("samples_per_shape", samples_per_shape, 1, 1000000);
  r.Interval("focal_mm", focal_mm, 1, 2000, "mm");
  if (focal_mm[0] <= 0) r.Fail("focal_mm/0", "focal length must be positive");
  r.Interval("roll", roll, -180, 180, "degrees");
  r.Within("hog_cells", hog_cells, 4, 10000, "cells");
  // The coarse stage widens the pruning window from prune_cells while it is at most
  // kMaxPruneCells (augment/align/align.cc): a larger start would prune every sample.
  r.Within("prune_cells", prune_cells, 0, kMaxPruneCells, "HOG cells");
  // Zero leaves the covariance singular (no whitening); LdaWhitener needs a positive ridge.
  if (!std::isfinite(lda_regularization)) r.Fail("lda_regularization", Str(Num(lda_regularization), " is not a finite number"));
  else r.Above("lda_regularization", lda_regularization, 0);
  r.OneOf("mask", mask, {"grabcut", "box", "annotation"});
  r.Within("fine_iterations", fine_iterations, 0, 100000);
  r.Within("fine_params_per_move", fine_params_per_move, 1, 10, "of 10 parameters");
  r.Within("part_passes", part_passes, 0, 10000);
  r.Within("part_iterations", part_iterations, 0, 10000);
  r.Within("render_size", render_size, 32, 4096, "pixels");
  r.Within("min_box_px", min_box_px, 1, 100000, "pixels");
  return e;
}

std::vector<OptionError> GuidedOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  for (auto [name, v] : {std::pair<const char*, double>{"w_p", w_p}, {"w_n", w_n}, {"w_r", w_r},
                         {"w_L", w_L}, {"w_l", w_l}}) {
    r.Within(name, v, 0, 1e6);
  }
  r.Above("s", s, 0);
  r.Within("window", window, 1, 4096, "pixels");
  return e;
}

std::vector<OptionError> ReflectanceMapOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Above("alpha", alpha, 0);
  r.Within("directions", directions, 2, 1024);
  r.Within("unobserved_weight", unobserved_weight, 0, 1);
  return e;
}

std::vector<OptionError> SynthesisOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.OneOf("method", method, {"guided", "reflectance-map", "projective", "projective-inpaint"});
  r.Within("resolution", resolution, 32, 8192, "pixels");
  r.Within("inpaint_radius", inpaint_radius, 0, 100, "pixels");
  Nested(&e, "guided", guided);
  Nested(&e, "reflectance_map", reflectance_map);
  return e;
}

std::vector<OptionError> ViewSamplingOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.OneOf("strategy", strategy, {"grid", "random", "rare"});
  r.Within("count", count, 0, 100000, "views per object");
  r.Interval("azimuth", azimuth, -360, 720, "degrees");
  r.Interval("elevation", elevation, -90, 90, "degrees");
  r.Interval("distance_scale", distance_scale, 0.05, 100, "times the source distance");
  r.Interval("roll", roll, -180, 180, "degrees");
  if (focal_mm) {
    r.Interval("focal_mm", *focal_mm, 1, 2000, "mm");
  }
  r.Within("azimuth_bins", azimuth_bins, 1, 360);
  r.Within("elevation_bins", elevation_bins, 1, 180);
  return e;
}

std::vector<OptionError> CompositeOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.OneOf("mode", mode, {"resynthesized", "paste-inpainted", "paste-negative"});
  r.Within("soft_edge_px", soft_edge_px, 0, 64, "pixels");
  r.Within("jpeg_quality", jpeg_quality, 1, 100);
  r.Within("occluded_below", occluded_below, 0, 1);
  r.Within("difficult_below", difficult_below, 0, 1);
  r.Within("difficult_min_height", difficult_min_height, 0, 100000, "pixels");
  r.Within("drop_below_px", drop_below_px, 0, 100000000, "pixels");
  if (difficult_below > occluded_below)
    r.Fail("difficult_below", Str(difficult_below, " is above occluded_below (", occluded_below, ")"));
  return e;
}

std::vector<OptionError> SourceOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Within("min_visible", min_visible, 0, 1);
  r.Within("occluded_share", occluded_share, 0, 1);
  return e;
}

std::vector<OptionError> OutputOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  if (dir.empty()) r.Fail("dir", "must not be empty");
  if (formats.empty()) r.Fail("formats", "must list at least one format");
  std::set<std::string> seen;
  for (size_t i = 0; i < formats.size(); ++i) {
    r.OneOf(Str("formats/", i), formats[i], {"voc", "coco", "yolo", "pascal3d"});
    if (!seen.insert(formats[i]).second) r.Fail(Str("formats/", i), Str("\"", formats[i], "\" is listed twice"));
  }
  if (synth_set.empty() || synth_set.find_first_of("/\\ ") != std::string::npos)
    r.Fail("synth_set", Str("\"", synth_set, "\" is not a valid image-set name"));
  return e;
}

std::vector<OptionError> DetectorOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  r.Within("components", components, 1, 64);
  r.Within("parts", parts, 0, 64);
  r.Within("cell_size", cell_size, 2, 64, "pixels");
  r.Within("interval", interval, 1, 64, "levels per octave");
  r.Above("C", C, 0);
  r.Within("latent_iterations", latent_iterations, 1, 100);
  r.Within("mining_rounds", mining_rounds, 1, 100);
  r.Within("cache_megabytes", cache_megabytes, 16, 1 << 20, "MiB");
  r.Within("positive_overlap", positive_overlap, 0, 1);
  r.Within("nms_overlap", nms_overlap, 0, 1);
  return e;
}

std::vector<OptionError> EvaluationOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  if (metrics.empty()) r.Fail("metrics", "must list at least one metric");
  for (size_t i = 0; i < metrics.size(); ++i) r.OneOf(Str("metrics/", i), metrics[i], {"voc07", "voc10"});
  if (test_sets.empty()) r.Fail("test_sets", "must list at least one image set");
  r.Within("min_overlap", min_overlap, 0, 1);
  r.Within("rare_elevation", rare_elevation, -90, 90, "degrees");
  return e;
}

std::vector<OptionError> ExperimentOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  if (components.empty()) r.Fail("components", "must list at least one component count");
  for (size_t i = 0; i < components.size(); ++i) r.Within(Str("components/", i), components[i], 1, 64);
  if (rows.empty()) r.Fail("rows", "must list at least one training row");
  std::set<std::string> names;
  for (size_t i = 0; i < rows.size(); ++i) {
    if (rows[i].name.empty()) r.Fail(Str("rows/", i, "/name"), "must not be empty");
    if (!names.insert(rows[i].name).second)
      r.Fail(Str("rows/", i, "/name"), Str("\"", rows[i].name, "\" is used by an earlier row"));
    if (rows[i].train.empty()) r.Fail(Str("rows/", i, "/train"), "must list at least one image set");
  }
  return e;
}

}  // namespace viewaug
