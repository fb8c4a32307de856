// The options of every stage, as the manifest describes them (datasets_manifest/schema/
// manifest.schema.json documents the same fields and defaults; a test keeps the two in step).
//
// Each struct lists its fields with the default's meaning and reports rule violations through
// Errors(): one OptionError per broken rule, naming the field by its manifest key (a JSON
// pointer fragment such as "elevation/1"), so the manifest loader can prefix the file and the
// pointer of the section. Check() is the programmatic form (Ceres' IsValid).
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace viewaug {

struct OptionError {
  std::string field;    // manifest key below the struct's section, e.g. "elevation/1"
  std::string message;  // e.g. "120 is above 90 (degrees)"
};

// Mixin giving Check() to every options struct from its Errors().
template <typename Derived>
struct Checkable {
  // True when no rule is broken; otherwise writes "field: message; ..." to *why.
  bool Check(std::string* why = nullptr) const {
    const auto errors = static_cast<const Derived*>(this)->Errors();
    if (why) {
      why->clear();
      for (const auto& e : errors) *why += (why->empty() ? "" : "; ") + e.field + ": " + e.message;
    }
    return errors.empty();
  }
};

using Range = std::array<double, 2>;  // [lo, hi], inclusive

// "render": how shape views are rendered (paper Sec. 3: representative lighting + AO).
struct RenderSettings : Checkable<RenderSettings> {
  std::string envmap;             // equirectangular HDR EXR; "" = blender-data's forest.exr
  double envmap_rotation = 0.0;   // degrees about +Z
  int ao_samples = 16;            // ambient-occlusion rays per pixel (0 = no AO)
  bool supersample = false;       // 2x2 supersampling
  // No background_sphere switch: each synthesis method sets the sphere it needs (guided and
  // projective render it so p, n, r, L exist everywhere, paper Sec. 3), so it is not an option.
  std::vector<OptionError> Errors() const;
};

// Largest alignment.prune_cells: the coarse stage retries with a wider window (p -> 2p + 1)
// while no sample survives, up to this many cells (augment/align/align.cc).
constexpr double kMaxPruneCells = 64;

// "alignment": 2D-to-3D alignment (paper Sec. 4).
struct AlignmentOptions : Checkable<AlignmentOptions> {
  // Where each object's alignment comes from: "align" runs the paper's coarse -> fine -> part
  // alignment on the box and the photo; "annotation" takes the dataset's own <viewpoint> (and
  // <shape> when it names a loadable model, else the class's first model), e.g. Pascal3D+.
  std::string source = "align";
  std::string database;            // shape-view database file; "" = OUTPUT/shapeview.db
  std::string lda_stats;           // whitening statistics file; "" = OUTPUT/lda_stats.bin
  std::vector<std::string> lda_photos;  // natural photos without the classes (globs); [] = Debian defaults
  int samples_per_shape = 256;     // shape-view samples per CAD shape (offline phase)
  bool vary_view = true;           // sample the 7-D view space (else a fixed turntable)
  bool vary_envmap = true;         // random envmap rotation per sample
  bool vary_roll = true;           // random roll per sample
  Range focal_mm = {20.0, 200.0};  // focal length range of the samples (mm, 36 mm sensor)
  Range roll = {-10.0, 10.0};      // roll range of the samples (degrees)
  int hog_cells = 150;             // approximate HOG cells of an exemplar template
  double prune_cells = 1.0;        // drop samples whose box differs by more than this (HOG cells), in [0, kMaxPruneCells]
  double lda_regularization = 0.01;  // added to the diagonal of Sigma; > 0
  std::string mask = "grabcut";    // query mask: "grabcut" (from the box), "box", "annotation"
  int fine_iterations = 300;       // simulated annealing iterations (fine)
  int fine_params_per_move = 3;    // parameters changed per move (of 10)
  int part_passes = 20;            // per-part passes
  int part_iterations = 20;        // iterations per pass
  int render_size = 120;           // longest side (px) of on-the-fly renders during annealing (above the
                                   // ~100 px a 150-cell FHOG template reads; 160 gave the same IoU, 1.6x slower)
  int min_box_px = 24;             // objects with a smaller box side are skipped
  std::vector<OptionError> Errors() const;
};

// "synthesis": novel-view synthesis (paper Sec. 3 and Sec. 5).
struct GuidedOptions : Checkable<GuidedOptions> {
  double w_p = 0.01;  // position weight (model in the unit cube)
  double w_n = 1.0;   // normal weight
  double w_r = 2.0;   // reflectance weight (Pellacini-style Phong distance)
  double w_L = 0.1;   // radiance weight
  double w_l = 1.0;   // image-locality weight
  double s = 3.0;     // sharpness exponent
  int window = 128;   // neighbourhood side at 512x512, scaled with resolution
  std::vector<OptionError> Errors() const;
};
struct ReflectanceMapOptions : Checkable<ReflectanceMapOptions> {
  double alpha = 4.0;              // kernel sharpness
  int directions = 32;             // table of directions x directions
  bool histogram_matching = true;  // CIE LAB histogram matching against the photo
  double unobserved_weight = 1e-4; // q_i for pixels of other materials
  std::vector<OptionError> Errors() const;
};
struct SynthesisOptions : Checkable<SynthesisOptions> {
  std::string method = "guided";  // guided | reflectance-map | projective | projective-inpaint
  int resolution = 512;           // working resolution (longest side) of the synthesis
  GuidedOptions guided;
  ReflectanceMapOptions reflectance_map;
  double inpaint_radius = 5.0;    // cv::inpaint radius for projective-inpaint
  std::vector<OptionError> Errors() const;
};

// "views": where on the viewing sphere novel views are sampled.
struct ViewSamplingOptions : Checkable<ViewSamplingOptions> {
  std::string strategy = "random";   // grid | random | rare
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

// "composite": how a synthesized object becomes a training image.
struct CompositeOptions : Checkable<CompositeOptions> {
  std::string mode = "resynthesized";  // resynthesized | paste-inpainted | paste-negative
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
  int difficult_min_height = 24;  // visible box lower than this (px): <difficult>1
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

// "detector": the DPM-style detector (Felzenszwalb et al. 2010, voc-release5).
struct DetectorOptions : Checkable<DetectorOptions> {
  int components = 3;          // mixture components (each with a mirrored partner)
  int parts = 8;               // parts per component (0 = root only)
  int cell_size = 8;           // HOG cell size (px)
  int interval = 10;           // pyramid levels per octave
  double C = 0.01;             // SVM regularisation per example (voc-release5 uses 0.001 for VOC-sized sets; 0.01 suits tens of positives)
  int latent_iterations = 4;   // relabel-positives iterations
  int mining_rounds = 4;       // hard-negative data-mining rounds per iteration
  int cache_megabytes = 1024;  // feature-cache limit
  double positive_overlap = 0.7;  // latent placements must overlap the box this much
  double nms_overlap = 0.5;
  bool bbox_prediction = true;
  std::vector<OptionError> Errors() const;
};

// "evaluation": PASCAL VOC AP.
struct EvaluationOptions : Checkable<EvaluationOptions> {
  std::vector<std::string> metrics = {"voc07", "voc10"};
  std::vector<std::string> test_sets = {"test", "test_rare", "test_common"};
  double min_overlap = 0.5;
  double rare_elevation = 30.0;    // degrees: "rare" = elevation >= this
  std::vector<OptionError> Errors() const;
};

// One training row of the experiment, e.g. {"name": "Side+synth", "train": ["train_side"], "synth": true}.
struct ExperimentRow {
  std::string name;
  std::vector<std::string> train;  // image-set references: the real positives
  bool synth = false;              // add synthesized views (of synth_from)
  // Sets whose synthesized views are added when synth is true; empty = the row's train sets.
  // The paper's Full+synth adds the 728 views made from the side set to the full set.
  std::vector<std::string> synth_from;
  const std::vector<std::string>& SynthSources() const { return synth_from.empty() ? train : synth_from; }
};

// "experiment": the paper's Tables 2 and 3.
struct ExperimentOptions : Checkable<ExperimentOptions> {
  std::vector<int> components = {3, 4, 5};
  std::vector<ExperimentRow> rows = {{"Side", {"train_side"}, false, {}},
                                     {"Side+synth", {"train_side"}, true, {}},
                                     {"Full", {"train_full"}, false, {}},
                                     {"Full+synth", {"train_full"}, true, {"train_side"}}};
  bool pilot = false;  // also the "Rendered" and "Resynthesized" rows of Table 1
  std::vector<OptionError> Errors() const;
};

}  // namespace viewaug
