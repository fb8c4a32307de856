#include "augment/pipeline/augment.h"

#include <signal.h>

#include <cerrno>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <set>

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "augment/align/align.h"
#include "augment/pipeline/align_setup.h"
#include "augment/align/shapeview_db.h"
#include "augment/mesh/parts.h"
#include "augment/pipeline/benchmark_gen.h"
#include "augment/pipeline/contact_sheet.h"
#include "augment/pipeline/instances.h"
#include "augment/pipeline/view_sampling.h"
#include "augment/render/gbuffer.h"
#include "augment/synth/synth.h"
#include "core/camera_json.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/rng.h"
#include "datasets_manifest/coco.h"
#include "datasets_manifest/dataset_loader.h"
#include "datasets_manifest/pascal3d.h"
#include "datasets_manifest/voc.h"
#include "datasets_manifest/yolo.h"

namespace viewaug {

using nlohmann::json;

namespace {

std::string ObjectKey(const std::string& id, int k) { return Str(id, "_", k); }

// Seconds spent per stage, summed over threads (timing.json; never part of the compared output).
class StageClock {
 public:
  using Clock = std::chrono::steady_clock;
  // Adds the time since `t0` to `stage` and returns now.
  Clock::time_point Add(std::atomic<double>& stage, Clock::time_point t0) {
    const auto t1 = Clock::now();
    const double dt = std::chrono::duration<double>(t1 - t0).count();
    double cur = stage.load();
    while (!stage.compare_exchange_weak(cur, cur + dt)) {
    }
    return t1;
  }
};

// Moves the principal point (lens shift) and the camera back until the object's mask is inside
// the image with a margin. Uses quarter-resolution geometry renders.
Camera FitView(const RenderScene& scene, ViewParams view, const Eigen::Vector3d& target, int w, int h,
               bool allow_cut) {
  Camera cam = CameraFromView(view, target, w, h);
  if (allow_cut) return cam;
  RenderOptions geo;
  geo.shade = false;
  geo.ao_samples = 0;
  geo.geometry = false;  // only the mask is read
  const double s = std::min(1.0, 160.0 / std::max(w, h));
  for (int iter = 0; iter < 6; ++iter) {
    const GBuffer g = Render(scene, cam.Scaled(s), geo);
    const cv::Rect r = cv::boundingRect(g.mask);
    if (r.area() == 0) break;
    const double W = g.width(), H = g.height();
    const double margin = 0.04;
    const bool inside = r.x >= margin * W && r.y >= margin * H && r.x + r.width <= (1 - margin) * W &&
                        r.y + r.height <= (1 - margin) * H;
    if (inside) break;
    // Centre the box, then back off if it is too large to fit.
    const double du = (r.x + 0.5 * r.width - 0.5 * W) / s, dv = (r.y + 0.5 * r.height - 0.5 * H) / s;
    view.shift_x += du / w;
    view.shift_y -= dv / w;
    const double grow = std::max(r.width / ((1 - 2.5 * margin) * W), r.height / ((1 - 2.5 * margin) * H));
    if (grow > 1) view.distance *= grow;
    cam = CameraFromView(view, target, w, h);
  }
  return cam;
}

}  // namespace

cv::Mat NegativeBackground(const fs::path& path, int w, int h, Rng& rng) {
  VA_CHECK(w > 0 && h > 0, "NegativeBackground: size ", w, "x", h);
  const cv::Mat img = ReadImage(path);  // BGR, non-empty
  // The smallest scale that covers w x h, times up to 1.4 so crops vary in scale too.
  const double s = std::max(static_cast<double>(w) / img.cols, static_cast<double>(h) / img.rows) * rng.Uniform(1.0, 1.4);
  const cv::Size size(std::max(w, static_cast<int>(img.cols * s + 0.5)), std::max(h, static_cast<int>(img.rows * s + 0.5)));
  cv::Mat big;
  if (size == img.size()) big = img;
  else cv::resize(img, big, size, 0, 0, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  const int x = static_cast<int>(rng.UniformInt(big.cols - w + 1)), y = static_cast<int>(rng.UniformInt(big.rows - h + 1));
  return big(cv::Rect(x, y, w, h)).clone();
}

cv::Mat InpaintRegion(const cv::Mat& photo, const cv::Mat& region255, double radius) {
  cv::Mat out;
  cv::inpaint(photo, region255, out, std::max(1.0, radius), cv::INPAINT_TELEA);
  return out;
}

cv::Mat InpaintMask(const cv::Mat& photo, cv::Mat mask255, double radius) {
  const int d = std::max(3, static_cast<int>(0.02 * std::max(photo.cols, photo.rows)));
  cv::dilate(mask255, mask255, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * d + 1, 2 * d + 1)));
  return InpaintRegion(photo, mask255, radius);
}

cv::Mat AlphaComposite(const cv::Mat& fg, const cv::Mat& mask255, const cv::Mat& bg, double soft_edge_px) {
  cv::Mat alpha;
  mask255.convertTo(alpha, CV_32F, 1.0 / 255);
  // Feathered inwards only: outside the mask the foreground is undefined (black in the
  // reflectance-map views), so an alpha blurred beyond it painted a dark ring round every object.
  if (soft_edge_px > 0) {
    cv::Mat inside = alpha.clone();
    cv::GaussianBlur(alpha, alpha, cv::Size(0, 0), soft_edge_px);
    alpha = cv::min(alpha, inside);
  }
  cv::Mat out(fg.size(), CV_8UC3);
  for (int y = 0; y < fg.rows; ++y) {
    const auto* f = fg.ptr<cv::Vec3b>(y);
    const auto* b = bg.ptr<cv::Vec3b>(y);
    const float* a = alpha.ptr<float>(y);
    auto* o = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < fg.cols; ++x)
      for (int c = 0; c < 3; ++c) o[x][c] = cv::saturate_cast<uchar>(a[x] * f[x][c] + (1 - a[x]) * b[x][c]);
  }
  return out;
}

namespace {

struct Work {
  const DatasetSpec* dataset;
  std::string set;
  ImageRecord record;
  int object = 0;
  const ClassSpec* cls;
};

const ClassSpec* FindClass(const Manifest& m, const std::string& name) {
  for (const auto& c : m.classes)
    if (c.name == name) return &c;
  return nullptr;
}

fs::path EnsureDataset(const Manifest& m, const DatasetSpec& d, bool quiet) {
  if (d.format == "generated") {
    GenerateOptions g;
    g.seed = m.seed;
    g.quiet = quiet;
    GenerateBenchmark(*d.generate, d.root, g);
  } else if (d.format != "voc" && d.format != "pascal3d") {
    throw InputError(Str(m.file.string(), ": dataset \"", d.name, "\": format ", d.format,
                         " is not supported by augment (use voc or pascal3d)"));
  }
  return d.root;
}

// Backgrounds of composite.mode "paste-negative": every image of sets.negatives, in the
// manifest's set order then the set file's order (so a seed picks the same one everywhere).
// Empty for the other modes; throws InputError when paste-negative has no negative image.
struct Negative {
  std::string dataset, id;
  fs::path path;
};
std::vector<Negative> ListNegatives(const Manifest& m, bool quiet) {
  std::vector<Negative> negatives;
  if (m.composite.mode != "paste-negative") return negatives;
  std::set<std::string> ensured;
  for (const auto& ref : m.augment_sets) ensured.insert(ref.dataset);
  std::set<std::string> listed;
  for (const auto& ref : m.negative_sets) {
    const DatasetSpec& d = m.Dataset(ref.dataset);
    if (ensured.insert(d.name).second) EnsureDataset(m, d, quiet);
    const VocDataset ds = LoadDataset(d, ref.set, DatasetLoadOptionsFor(m));
    for (const auto& rec : ds.images)
      if (listed.insert(Str(d.name, "/", rec.id)).second) negatives.push_back({d.name, rec.id, ds.ImagePath(rec)});
  }
  if (negatives.empty())
    throw InputError(Str(m.file.string(), ": composite.mode \"paste-negative\" needs negative images (sets.negatives)"));
  return negatives;
}

std::vector<std::string> SortedStems(const fs::path& dir, const std::string& ext) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() == ext) out.push_back(e.path().stem().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

std::string SyntheticId(const std::string& id, int object_index, int view_index) {
  char v[16];
  std::snprintf(v, sizeof v, "%02d", view_index);
  return Str(id, "_o", object_index, "_v", v);
}

json AlignmentToJson(const ObjectAlignment& a) {
  json parts = json::array();
  for (const auto& p : a.transforms.parts) parts.push_back(Matrix4ToJson(p));
  return {{"shape", a.shape},
          {"camera", CameraToJson(a.camera)},
          {"view", ViewToJson(a.view)},
          {"target", Vec3ToJson(a.target)},
          {"model", Matrix4ToJson(a.transforms.model)},
          {"scale", Vec3ToJson(a.transforms.scale)},
          {"parts", parts},
          {"parts_k", a.parts_k},
          {"details", a.details}};
}

ObjectAlignment AlignmentFromJson(const json& j, const std::string& source) {
  try {
    ObjectAlignment a;
    a.shape = j.at("shape");
    a.camera = CameraFromJson(j.at("camera"));
    a.view = ViewFromJson(j.at("view"));
    a.target = Vec3FromJson(j.at("target"));
    a.transforms.model = Matrix4FromJson(j.at("model"));
    a.transforms.scale = Vec3FromJson(j.at("scale"));
    for (const auto& p : j.at("parts")) a.transforms.parts.push_back(Matrix4FromJson(p));
    a.parts_k = j.value("parts_k", 0);
    a.details = j.value("details", json::object());
    return a;
  } catch (const std::exception& e) {  // json's, and the readers' invalid_argument
    throw InputError(Str(source, ": not an alignment (", e.what(), ")"));
  }
}

Aligner AnnotationAligner(MeshCache* cache) {
  return [cache](const AlignRequest& req) {
    const cv::Mat& photo = req.photo;
    const ImageRecord& rec = req.record;
    const int k = req.object_index;
    const ClassSpec& cls = req.cls;
    const Object& obj = rec.objects.at(k);
    if (!obj.viewpoint) throw InputError(Str(rec.id, ": object ", k, " has no <viewpoint> (alignment.source is \"annotation\")"));
    ObjectAlignment a;
    std::shared_ptr<const Mesh> mesh;
    if (obj.shape) {
      try {
        mesh = cache->Get(obj.shape->model);
        a.shape = obj.shape->model;
        a.transforms.scale = obj.shape->stretch;
      } catch (const InputError& e) {
        LogWarning(rec.id, ": object ", k, "'s <shape> ", obj.shape->model, " does not load (", e.what(),
                   "); using the class's first model ", cls.models.at(0));
        mesh.reset();
      }
    }
    if (!mesh) {
      a.shape = cls.models.at(0);
      mesh = cache->Get(a.shape);
    }
    BoundingBox bb = mesh->Bounds();
    const Eigen::Vector3d s = a.transforms.scale;
    a.target = Eigen::Vector3d(bb.Center().x() * s.x(), bb.Center().y() * s.y(), bb.Center().z() * s.z());
    a.view = *obj.viewpoint;
    a.camera = CameraFromView(a.view, a.target, photo.cols, photo.rows);
    a.details = {{"source", "annotation"}};
    return a;
  };
}

Aligner PaperAligner(const Manifest& m) {
  const std::string path = AlignDatabasePath(m);
  std::error_code ec;
  if (!fs::exists(path, ec))
    throw InputError(Str(path, ": no shape-view database; run `viewaug build-db ", m.file.string(), "` first"));
  auto db = std::make_shared<ShapeViewDatabase>(LoadShapeViewDatabase(path));
  auto library = std::make_shared<ShapeLibrary>(db.get());
  const std::string envmap = AlignEnvmap(m);
  const AlignmentOptions options = m.alignment;
  const uint64_t seed = m.seed;
  return [db, library, envmap, options, seed](const AlignRequest& req) {
    AlignQuery q;
    q.photo = req.photo;
    const Object& ob = req.record.objects.at(req.object_index);
    q.box = ob.box;
    // Only the visible part is matched: other instances' pixels are not this object's, and a
    // box side on the border of a truncated object is no silhouette edge.
    q.exclude = req.exclude;
    if (ob.truncated) q.truncated = BorderSides(ob.box, req.photo.cols, req.photo.rows);
    q.image_id = req.record.id;
    q.object_index = req.object_index;
    q.class_name = req.cls.name;
    const Alignment r = AlignObject(*db, *library, q, options, seed, {}, envmap);
    ObjectAlignment a;
    a.shape = r.shape_spec;
    a.camera = r.camera;
    a.view = r.view;
    a.transforms.scale = r.scale;
    a.transforms.parts = r.parts;
    int shape = -1;
    for (size_t i = 0; i < db->shapes.size(); ++i)
      if (db->shapes[i].spec == r.shape_spec) shape = static_cast<int>(i);
    VA_CHECK(shape >= 0, "aligned shape ", r.shape_spec, " is not in the database");
    a.parts_k = r.parts.empty() ? 0 : std::max(1, db->shapes[shape].parts);
    const BoundingBox bb = library->Get(shape)->Bounds();
    a.target = Eigen::Vector3d(bb.Center().x() * r.scale.x(), bb.Center().y() * r.scale.y(), bb.Center().z() * r.scale.z());
    // Scores only: timings would make the output depend on the machine.
    json stages = json::array();
    for (const auto& st : r.stages) stages.push_back({{"name", st.name}, {"score", st.score}});
    a.details = {{"source", "align"}, {"stages", stages}};
    return a;
  };
}

void EnsureGeneratedDatasets(const Manifest& m, bool quiet) {
  for (const auto& d : m.datasets)
    if (d.format == "generated") EnsureDataset(m, d, quiet);
}

bool AugmentRunOptions::Check(std::string* why) const {
  if (num_shards < 1 || shard < 0 || shard >= num_shards)
    return *why = Str("shard ", shard, "/", num_shards, " is not K/N with 0 <= K < N"), false;
  return true;
}

namespace {

std::string HexKey(const json& j) { return HexHash(j.dump()); }

// What an object's alignment depends on (its cache key, stored in align/<key>.json): the
// alignment options, the class's CAD list and parts, the photo's bytes, the object's annotation
// (box, and viewpoint/shape for "annotation"), the seed and the shape-view database's bytes.
// What every cache key of one run shares, computed once per run: the effective manifest and
// the shape-view database's hash.
struct RunKeys {
  json manifest;              // ManifestToJson
  std::string db = "none";    // "align": hash of the database's bytes
};

std::string AlignmentKey(const Manifest& m, const RunKeys& keys, const Work& w, const std::string& photo_bytes) {
  const json& mj = keys.manifest;
  const Object& ob = w.record.objects[w.object];
  json obj = {{"name", ob.name}, {"box", {ob.box.xmin, ob.box.ymin, ob.box.xmax, ob.box.ymax}}};
  if (ob.viewpoint) obj["viewpoint"] = ViewToJson(*ob.viewpoint);
  if (ob.shape)
    obj["shape"] = {{"model", ob.shape->model}, {"stretch", {ob.shape->stretch.x(), ob.shape->stretch.y(), ob.shape->stretch.z()}}};
  return HexKey({{"alignment", mj.at("alignment")},
                 {"render", mj.at("render")},
                 {"class", {{"name", w.cls->name}, {"models", w.cls->models}, {"parts", w.cls->parts}}},
                 {"photo", HashString(photo_bytes)},
                 {"size", {w.record.width, w.record.height}},
                 {"object", obj},
                 {"seed", m.seed},
                 {"database", keys.db}});
}

// What the views of an aligned object depend on besides their alignment (stored in each view's
// provenance: a view is reused only when its key matches).
std::string ViewsKey(const Manifest& m, const RunKeys& keys, const std::string& alignment_key,
                     const std::string& masks_key) {
  const json& mj = keys.manifest;
  return HexKey({{"alignment", alignment_key}, {"masks", masks_key}, {"render", mj.at("render")},
                 {"synthesis", mj.at("synthesis")}, {"views", mj.at("views")}, {"composite", mj.at("composite")},
                 {"sources", mj.at("sources")}, {"negatives", mj.at("sets").value("negatives", json::array())},
                 {"seed", m.seed}});
}

// Removes the views first, first + 1, ... of object k of image `id` (up to the first missing one).
void RemoveViewsFrom(const fs::path& out, const std::string& id, int k, int first) {
  for (int v = first;; ++v) {
    const std::string sid = SyntheticId(id, k, v);
    std::error_code ec;
    if (!fs::remove(out / "provenance" / (sid + ".json"), ec)) break;
    for (const fs::path f : {out / "JPEGImages" / (sid + ".jpg"), out / "Annotations" / (sid + ".xml"),
                             out / "SegmentationObject" / (sid + ".png")})
      fs::remove(f, ec);
  }
}

// A view is done when its provenance (written last) exists and was made with `key`.
bool ViewDone(const fs::path& prov, const std::string& key) {
  std::error_code ec;
  if (!fs::exists(prov, ec)) return false;
  try {
    return json::parse(ReadFile(prov)).value("key", std::string()) == key;
  } catch (const std::exception&) {
    return false;  // a hand-edited or broken file: made again
  }
}

// The kind of a non-InputError exception, for skipped/ and the summary.
std::string ExceptionKind(const std::exception& e) {
  if (dynamic_cast<const cv::Exception*>(&e)) return "opencv";
  if (dynamic_cast<const json::exception*>(&e)) return "json";
  if (dynamic_cast<const std::bad_alloc*>(&e)) return "out-of-memory";
  if (dynamic_cast<const LogicError*>(&e)) return "internal";
  return "error";
}

// Everything the views of one source object share once it is aligned.
struct PreparedObject {
  cv::Mat photo;
  InstanceMasks masks;
  ObjectAlignment alignment;
  std::unique_ptr<RenderScene> scene;
  cv::Mat render_mask;  // the aligned model's silhouette in the photo (0/255), made on first use
  fs::path align_file;
  std::string views_key;  // ViewsKey of this object
};

// Per-stage seconds, summed over threads (timing.json; never part of the compared output):
// read (photo + mesh + scene), align, fit (FitView), synthesize, composite, write.
struct StageTimes {
  std::atomic<double> read{0}, align{0}, fit{0}, synth{0}, composite{0}, write{0};
};

// Stage 1: the photo, its instance masks and the object's alignment (cached in align/).
// Throws InputError when the object cannot be a source.
PreparedObject PrepareObject(const Manifest& m, const Work& w, const fs::path& out, const Aligner& aligner,
                             const RunKeys& keys, MeshCache* cache, StageTimes* times, StageClock* clock,
                             std::string* stage) {
  auto t0 = StageClock::Clock::now();
  PreparedObject p;
  *stage = "read";
  const fs::path photo_path = w.dataset->root / "JPEGImages" / w.record.filename;
  const std::string photo_bytes = ReadFile(photo_path);
  p.photo = ReadImage(photo_path);
  if (p.photo.cols != w.record.width || p.photo.rows != w.record.height)
    throw InputError(Str(w.record.id, ": image is ", p.photo.cols, "x", p.photo.rows, " but the annotation says ",
                         w.record.width, "x", w.record.height));
  const fs::path seg = w.dataset->root / "SegmentationObject" / (w.record.id + ".png");
  p.masks = LoadInstanceMasks(seg, w.record);
  std::error_code ec;
  const std::string masks_key = p.masks.segmented ? Str(HashString(ReadFile(seg))) : "boxes";
  const Box& box = w.record.objects[w.object].box;
  if (std::min(box.Width(), box.Height()) < m.alignment.min_box_px)
    throw InputError(Str(w.record.id, ": object ", w.object, " box ", box.Width(), "x", box.Height(),
                         " is smaller than alignment.min_box_px ", m.alignment.min_box_px));
  p.align_file = out / "align" / (ObjectKey(w.record.id, w.object) + ".json");
  const std::string key = AlignmentKey(m, keys, w, photo_bytes);
  bool have = false;
  if (fs::exists(p.align_file, ec)) {
    // Reused only when made from the same inputs; a corrupt or stale file is recomputed.
    try {
      const json j = json::parse(ReadFile(p.align_file));
      if (j.value("cache_key", std::string()) == key) {
        p.alignment = AlignmentFromJson(j, p.align_file.string());
        have = true;
      } else {
        LogInfo(p.align_file.string(), ": made from other inputs (options, database, CAD list, photo or box); realigning");
      }
    } catch (const std::exception& e) {
      LogWarning(p.align_file.string(), ": unreadable (", e.what(), "); realigning");
    }
  }
  if (!have) {
    t0 = clock->Add(times->read, t0);
    *stage = "align";
    AlignRequest req{p.photo, w.record, w.object, *w.cls, OtherInstancesMask(p.masks, w.object)};
    p.alignment = aligner(req);
    t0 = clock->Add(times->align, t0);
    json j = AlignmentToJson(p.alignment);
    j["cache_key"] = key;
    WriteFileAtomic(p.align_file, j.dump(2) + "\n");
  }
  p.views_key = ViewsKey(m, keys, key, masks_key);
  *stage = "scene";
  const ObjectAlignment& a = p.alignment;
  Mesh mesh = *cache->Get(a.shape);
  if (!a.transforms.parts.empty()) {
    // The part matrices refer to the alignment's segmentation: make the same one.
    PartOptions po;
    po.num_parts = std::max(1, a.parts_k);
    SegmentParts(&mesh, po);
  }
  p.scene = std::make_unique<RenderScene>(std::move(mesh));
  if (!a.transforms.parts.empty() && static_cast<int>(a.transforms.parts.size()) != p.scene->num_parts())
    throw InputError(Str(p.align_file.string(), ": ", a.transforms.parts.size(), " part transforms for a shape with ",
                         p.scene->num_parts(), " parts"));
  p.scene->SetTransforms(a.transforms);
  clock->Add(times->read, t0);
  return p;
}

// The aligned model's silhouette in the photo (0/255).
const cv::Mat& SourceRenderMask(PreparedObject* p) {
  if (p->render_mask.empty()) {
    RenderOptions geo;
    geo.shade = false;
    geo.ao_samples = 0;
    geo.geometry = false;  // only the mask is read
    p->render_mask = Render(*p->scene, p->alignment.camera, geo).mask * 255;
  }
  return p->render_mask;
}

// A composited synthetic image and what it shows.
struct ComposedView {
  cv::Mat image;
  std::string composite;  // the mode used
  json background;        // paste-negative: which negative
  ComposedInstances others;
  int64_t inpaint_kept_px = 0;
};

}  // namespace

AugmentSummary RunAugmentation(const Manifest& m, const AugmentRunOptions& o, Aligner aligner) {
  std::string why;
  if (!o.Check(&why)) throw InputError(why);
  const fs::path out = m.OutputDir();
  fs::create_directories(out);
  RemoveStaleTemporaries(out);  // resuming after a kill (DESIGN.md: no partial files left)
  {
    // The effective manifest, with the output folder as "." so that shards of one run (and
    // the merged folder) hold identical copies that load with their own folder as output.
    json effective = ManifestToJson(m);
    effective["output"]["dir"] = ".";
    const std::string text = effective.dump(2) + "\n";
    std::error_code ec;
    if (fs::exists(out / "manifest.json", ec) && ReadFile(out / "manifest.json") != text)
      LogWarning(out.string(), " holds the output of a different manifest; items made with it are kept only if still valid names");
    WriteFileAtomic(out / "manifest.json", text);
  }
  MeshCache cache;
  if (!aligner) {
    aligner = m.alignment.source == "annotation" ? AnnotationAligner(&cache) : PaperAligner(m);
  }

  // Stage 0, the plan: every object of a manifest class in the augment sets, in a fixed order
  // (sets, then images, then objects); whether each may be a source is decided per item.
  std::vector<Work> work;
  std::set<std::string> seen;
  std::vector<ViewParams> source_views;
  for (const auto& ref : m.augment_sets) {
    const DatasetSpec& d = m.Dataset(ref.dataset);
    const fs::path root = EnsureDataset(m, d, o.quiet);
    VocDataset ds = LoadDataset(d, ref.set, DatasetLoadOptionsFor(m));
    // An empty set is a mistake in the manifest (or the dataset), not "nothing to do".
    if (ds.images.empty())
      throw InputError(Str((root / "ImageSets" / "Main" / (ref.set + ".txt")).string(), ": image set '", ref.set,
                           "' of dataset '", d.name, "' is empty: nothing to augment"));
    for (auto& rec : ds.images) {
      for (int k = 0; k < static_cast<int>(rec.objects.size()); ++k) {
        const Object& obj = rec.objects[k];
        const ClassSpec* cls = FindClass(m, obj.name);
        if (!cls) continue;
        if (!obj.difficult && obj.viewpoint) source_views.push_back(*obj.viewpoint);
        if (!seen.insert(ObjectKey(rec.id, k)).second) continue;
        work.push_back({&d, ref.set, rec, k, cls});
      }
    }
  }
  const ViewHistogram histogram = BinViews(source_views, m.views);
  const std::vector<Negative> negatives = ListNegatives(m, o.quiet);
  // The manifest and the database's bytes are part of every cache key (once per run, not per object).
  RunKeys keys;
  keys.manifest = ManifestToJson(m);
  if (m.alignment.source == "align") {
    std::error_code ec;
    const fs::path db = AlignDatabasePath(m);
    if (fs::exists(db, ec)) keys.db = Str(HashString(ReadFile(db)));
  }
  std::vector<size_t> mine;
  for (size_t i = 0; i < work.size(); ++i)
    if (static_cast<int>(i % o.num_shards) == o.shard) mine.push_back(i);
  if (o.max_objects >= 0 && mine.size() > static_cast<size_t>(o.max_objects)) mine.resize(o.max_objects);

  AugmentSummary summary;
  summary.objects = static_cast<int>(mine.size());
  std::mutex mu;
  std::atomic<int> written{0}, reused{0}, aligned{0}, excluded{0};
  StageTimes times;
  StageClock clock;
  const auto t_start = StageClock::Clock::now();
  Progress progress("augment (views)", static_cast<int64_t>(mine.size()) * m.views.count, o.quiet);
  ParallelFor(0, static_cast<int64_t>(mine.size()), [&](int64_t wi) {
    const Work& w = work[mine[wi]];
    const std::string key = ObjectKey(w.record.id, w.object);
    const Object& source_obj = w.record.objects[w.object];
    auto exclude = [&](const std::string& reason, const json& extra) {
      json e = {{"image", w.record.id}, {"object", w.object}, {"set", w.set}, {"class", source_obj.name},
                {"reason", reason}};
      e.update(extra);
      WriteFileAtomic(out / "excluded" / (key + ".json"), e.dump(2) + "\n");
      RemoveViewsFrom(out, w.record.id, w.object, 0);  // made by a run when it was a source
      ++excluded;
      progress.Add(m.views.count);
    };
    if (const std::string reason = SourceExclusion(source_obj, m.sources); !reason.empty()) {
      exclude(reason, json::object());
      return;
    }
    std::string stage = "read";
    try {
      PreparedObject p = PrepareObject(m, w, out, aligner, keys, &cache, &times, &clock, &stage);
      ++aligned;
      if (source_obj.occluded) {
        const double share = SourceVisibleShare(p.masks, w.object, source_obj,
                                                p.masks.segmented ? SourceRenderMask(&p) : cv::Mat(), m.sources);
        if (share < m.sources.min_visible) {
          exclude("visible share", {{"visible_share", share}, {"min_visible", m.sources.min_visible}});
          return;
        }
      }
      {
        // A source now: what an earlier run with other options or inputs said of it is stale.
        std::error_code ec;
        fs::remove(out / "excluded" / (key + ".json"), ec);
        fs::remove(out / "skipped" / (key + ".json"), ec);
      }
      const ObjectAlignment& a = p.alignment;
      Rng view_rng(DeriveSeed(m.seed, w.record.id, w.object, -1));
      const auto views = SampleViews(m.views, a.view, histogram, view_rng);
      // Views past the count (left by a run with a larger views.count) are no longer part of the output.
      RemoveViewsFrom(out, w.record.id, w.object, static_cast<int>(views.size()));
      cv::Mat inpainted;  // the photo without the object, made on first use
      int64_t inpaint_kept = 0;
      SynthesisCache synth_cache;  // source render, linear photo, reflectance maps: once per object
      auto t0 = StageClock::Clock::now();
      for (int v = 0; v < static_cast<int>(views.size()); ++v) {
        const std::string sid = SyntheticId(w.record.id, w.object, v);
        const fs::path prov = out / "provenance" / (sid + ".json");
        if (ViewDone(prov, p.views_key)) {
          ++reused;
          progress.Add();
          continue;
        }
        stage = "synthesize";
        const uint64_t seed = DeriveSeed(m.seed, w.record.id, w.object, v);
        SynthesisInput in;
        in.photo = p.photo;
        in.scene = p.scene.get();
        in.source = a.camera;
        in.cache = &synth_cache;
        in.target = FitView(*p.scene, views[v], a.target, p.photo.cols, p.photo.rows, m.composite.allow_border_cut);
        in.render.envmap = m.render.envmap;
        in.render.envmap_rotation_deg = m.render.envmap_rotation;
        in.render.ao_samples = m.render.ao_samples;
        in.render.supersample = m.render.supersample ? 2 : 1;
        in.render.seed = seed;
        t0 = clock.Add(times.fit, t0);
        const SynthesisResult r = Synthesize(in, m.synthesis);
        t0 = clock.Add(times.synth, t0);
        const cv::Rect rb = cv::boundingRect(r.mask);
        if (rb.area() == 0) throw InputError(Str(sid, ": the object left the novel view entirely"));
        stage = "composite";
        // Stage: composite. A resynthesized frame moves the whole background with the camera,
        // other instances included, so with other instances in the photo the view is pasted.
        ComposedView cv;
        const bool alone = w.record.objects.size() == 1;
        const bool full_frame = m.composite.mode == "resynthesized" && m.synthesis.method == "guided" && alone;
        if (full_frame) {
          cv.image = r.image;
          cv.composite = "resynthesized";
        } else if (m.composite.mode == "paste-negative") {
          // The negative and its crop draw from their own stream of the view's seed, so they do
          // not depend on how many numbers synthesis draws.
          Rng neg_rng(DeriveSeed(seed, "paste-negative"));
          const Negative& n = negatives[neg_rng.UniformInt(negatives.size())];
          const cv::Mat bg = NegativeBackground(n.path, p.photo.cols, p.photo.rows, neg_rng);
          cv.image = AlphaComposite(r.image, r.mask, bg, m.composite.soft_edge_px);
          cv.composite = "paste-negative";
          cv.background = {{"dataset", n.dataset}, {"image", n.id}};
        } else {
          if (inpainted.empty()) {
            const int d = std::max(3, static_cast<int>(0.02 * std::max(p.photo.cols, p.photo.rows)));
            const cv::Mat region = SourceInpaintRegion(p.masks, w.object, SourceRenderMask(&p), d, &inpaint_kept);
            inpainted = InpaintRegion(p.photo, region, m.synthesis.inpaint_radius);
          }
          cv.image = AlphaComposite(r.image, r.mask, inpainted, m.composite.soft_edge_px);
          cv.composite = "paste-inpainted";
          cv.inpaint_kept_px = inpaint_kept;
          cv.others = ComposeOtherInstances(w.record, w.object, p.masks, r.mask, m.composite, m.sources);
        }
        t0 = clock.Add(times.composite, t0);
        stage = "write";
        // Stage: write (image, annotation, instance mask, provenance last).
        ImageRecord rec;
        rec.id = sid;
        rec.filename = sid + ".jpg";
        rec.width = cv.image.cols;
        rec.height = cv.image.rows;
        rec.segmented = true;
        Object obj;
        obj.name = w.cls->name;
        const ViewParams tv = ViewFromCamera(in.target, a.target);
        obj.pose = PoseFromAzimuth(tv.azimuth);
        obj.truncated = rb.x == 0 || rb.y == 0 || rb.x + rb.width == cv.image.cols || rb.y + rb.height == cv.image.rows;
        obj.box = TightBox(r.mask);
        obj.viewpoint = tv;
        obj.shape = ShapeRef{a.shape, a.transforms.scale};
        rec.objects.push_back(obj);
        for (const auto& other : cv.others.objects) rec.objects.push_back(other);
        WriteImage(out / "JPEGImages" / rec.filename, cv.image, m.composite.jpeg_quality);
        WriteIndexMask(out / "SegmentationObject" / (sid + ".png"),
                      SyntheticIndexMask(r.mask, cv.others, p.masks.segmented));
        WriteVocAnnotation(out / "Annotations" / (sid + ".xml"), rec);
        json pj = {{"id", sid}, {"dataset", w.dataset->name}, {"set", w.set}, {"source_image", w.record.id},
                   {"object", w.object}, {"class", w.cls->name}, {"shape", a.shape}, {"view", ViewToJson(tv)},
                   {"method", m.synthesis.method}, {"composite", cv.composite},
                   {"seed", seed}, {"manifest_seed", m.seed}, {"key", p.views_key}};
        if (!cv.background.is_null()) pj["background"] = cv.background;
        if (!cv.others.report.empty()) pj["instances"] = cv.others.report;
        if (cv.inpaint_kept_px > 0) pj["inpaint_kept_px"] = cv.inpaint_kept_px;
        if (cv.composite != m.composite.mode)
          pj["composite_note"] = "the photo holds other instances: a resynthesized frame would move them";
        WriteFileAtomic(prov, pj.dump(2) + "\n");  // last: marks the item done
        t0 = clock.Add(times.write, t0);
        ++written;
        progress.Add();
      }
    } catch (const std::exception& e) {
      // One object never costs the run: whatever it throws (bad input, OpenCV, JSON, memory, a
      // broken invariant) is recorded with its stage and the other items go on.
      const std::string kind = dynamic_cast<const InputError*>(&e) ? "input" : ExceptionKind(e);
      const json s = {{"image", w.record.id}, {"object", w.object}, {"set", w.set}, {"stage", stage},
                      {"error", kind}, {"reason", e.what()}};
      WriteFileAtomic(out / "skipped" / (key + ".json"), s.dump(2) + "\n");
      std::lock_guard<std::mutex> lock(mu);
      summary.problems.push_back(Str("skipped ", key, ": ", e.what(), " [stage ", stage, ", ", kind, " error]"));
      progress.Add(m.views.count);
    }
  });
  progress.Finish();
  std::sort(summary.problems.begin(), summary.problems.end());
  summary.skipped = static_cast<int>(summary.problems.size());
  summary.aligned = aligned;
  summary.excluded = excluded;
  summary.views_written = written;
  summary.views_reused = reused;
  json timing = {{"items_wall_s", std::chrono::duration<double>(StageClock::Clock::now() - t_start).count()},
                 {"read_s", times.read.load()}, {"align_s", times.align.load()}, {"fit_s", times.fit.load()},
                 {"synthesize_s", times.synth.load()}, {"composite_s", times.composite.load()},
                 {"write_s", times.write.load()}, {"views_written", written.load()}, {"shard", o.shard},
                 {"num_shards", o.num_shards}};
  WriteFileAtomic(out / "timing.json", timing.dump(2) + "\n");
  if (o.strict && summary.skipped > 0)
    throw InputError(Str(summary.skipped, " objects were skipped (--strict); first: ", summary.problems[0]));
  if (o.finalize) {
    const auto tf = StageClock::Clock::now();
    FinalizeAugmentation(m, out);
    timing["finalize_s"] = std::chrono::duration<double>(StageClock::Clock::now() - tf).count();
    WriteFileAtomic(out / "timing.json", timing.dump(2) + "\n");
  }
  return summary;
}

void FinalizeAugmentation(const Manifest& m, const fs::path& out) {
  // Synthetic items on disk, by source image.
  std::map<std::string, std::vector<std::string>> synth_by_source;
  std::vector<std::string> synth_ids = SortedStems(out / "provenance", ".json");
  for (const auto& sid : synth_ids) {
    const json p = json::parse(ReadFile(out / "provenance" / (sid + ".json")));
    synth_by_source[Str(p.at("dataset").get<std::string>(), "/", p.at("source_image").get<std::string>())].push_back(sid);
  }
  std::vector<ImageRecord> synth_records;
  for (const auto& sid : synth_ids) synth_records.push_back(ReadVocAnnotation(out / "Annotations" / (sid + ".xml")));
  // The manifest's classes, then any other class annotated in the source photos (their
  // instances are kept in the synthetic images, so every format must know them).
  std::vector<std::string> classes;
  for (const auto& c : m.classes) classes.push_back(c.name);
  std::set<std::string> extra;
  auto note_classes = [&](const std::vector<ImageRecord>& recs) {
    for (const auto& r : recs)
      for (const auto& ob : r.objects)
        if (std::find(classes.begin(), classes.end(), ob.name) == classes.end()) extra.insert(ob.name);
  };
  note_classes(synth_records);
  std::vector<VocDataset> sources;
  for (const auto& ref : m.augment_sets) {
    sources.push_back(LoadDataset(m.Dataset(ref.dataset), ref.set, DatasetLoadOptionsFor(m)));
    note_classes(sources.back().images);
  }
  classes.insert(classes.end(), extra.begin(), extra.end());
  WriteVocDataset(out, m.output.synth_set, synth_records, classes);

  std::vector<ImageRecord> all = synth_records;
  std::set<std::string> in_all(synth_ids.begin(), synth_ids.end());
  for (size_t si = 0; si < m.augment_sets.size(); ++si) {
    const SetRef& ref = m.augment_sets[si];
    const DatasetSpec& d = m.Dataset(ref.dataset);
    const VocDataset& ds = sources[si];
    std::vector<ImageRecord> merged;
    for (const auto& rec : ds.images) {
      // Originals are copied (with their instance masks) so the output is a self-contained dataset.
      const fs::path jpg = out / "JPEGImages" / rec.filename;
      std::error_code ec;
      if (!fs::exists(jpg, ec)) WriteFileAtomic(jpg, ReadFile(ds.ImagePath(rec)));
      const fs::path seg = ds.SegmentationPath(rec.id), seg_out = out / "SegmentationObject" / (rec.id + ".png");
      if (fs::exists(seg, ec) && !fs::exists(seg_out, ec)) WriteFileAtomic(seg_out, ReadFile(seg));
      WriteVocAnnotation(out / "Annotations" / (rec.id + ".xml"), rec);
      merged.push_back(rec);
      if (in_all.insert(rec.id).second) all.push_back(rec);
    }
    WriteVocDataset(out, ref.set, ds.images, classes);
    for (const auto& rec : ds.images) {
      auto it = synth_by_source.find(Str(d.name, "/", rec.id));
      if (it == synth_by_source.end()) continue;
      for (const auto& sid : it->second)
        for (const auto& s : synth_records)
          if (s.id == sid) merged.push_back(s);
    }
    WriteVocDataset(out, ref.set + "+" + m.output.synth_set, merged, classes);
  }
  std::sort(all.begin(), all.end(), [](const ImageRecord& a, const ImageRecord& b) { return a.id < b.id; });
  for (const auto& f : m.output.formats) {
    if (f == "coco") {
      CocoOptions co;
      co.classes = classes;
      // Instance masks: the synthetic images' and the originals' copied SegmentationObject
      // PNGs. A source mask that does not fit its annotation is left out (box only), with a warning.
      co.instance_masks = [&out](const ImageRecord& r) -> cv::Mat {
        const fs::path png = out / "SegmentationObject" / (r.id + ".png");
        std::error_code ec;
        if (!fs::exists(png, ec)) return {};
        try {
          cv::Mat mask = ReadIndexMask(png);
          CheckIndexMask(mask, r);
          return mask;
        } catch (const InputError& e) {
          LogWarning(png.string(), ": not used for coco.json segmentation (", e.what(), ")");
          return {};
        }
      };
      WriteCoco(out / "coco.json", all, co);
    }
    if (f == "pascal3d") WritePascal3dRecords(out / "PASCAL3D", all, classes);
    if (f == "yolo") {
      // YOLO tools find labels/<id>.txt beside images/<id>.jpg: link the images there.
      for (const auto& r : all) {
        const fs::path dst = out / "yolo" / "images" / r.filename;
        std::error_code ec;
        if (fs::exists(dst, ec)) continue;
        fs::create_directories(dst.parent_path());
        fs::create_hard_link(out / "JPEGImages" / r.filename, dst, ec);
        if (ec) WriteFileAtomic(dst, ReadFile(out / "JPEGImages" / r.filename));
      }
      YoloOptions yo;
      yo.classes = classes;
      WriteYolo(out / "yolo", all, yo);
    }
  }
  // Summary: deterministic (no timings).
  json skipped = json::array();
  for (const auto& k : SortedStems(out / "skipped", ".json")) skipped.push_back(json::parse(ReadFile(out / "skipped" / (k + ".json"))));
  // Objects that were not sources (sources.*), counted per class and reason.
  json excluded = json::object();
  for (const auto& k : SortedStems(out / "excluded", ".json")) {
    const json e = json::parse(ReadFile(out / "excluded" / (k + ".json")));
    json& c = excluded[e.value("class", std::string("?"))];
    if (!c.is_object()) c = json::object();
    const std::string reason = e.value("reason", std::string("?"));
    c[reason] = c.value(reason, 0) + 1;
  }
  const json summary = {{"synthetic_images", synth_ids.size()}, {"images", all.size()},
                        {"sets", [&] {
                           json s = json::array();
                           for (const auto& ref : m.augment_sets) s.push_back(ref.set + "+" + m.output.synth_set);
                           return s;
                         }()},
                        {"skipped", skipped},
                        {"excluded_sources", excluded},
                        {"classes", classes},
                        {"method", m.synthesis.method},
                        {"views_per_object", m.views.count}};
  WriteFileAtomic(out / "summary.json", summary.dump(2) + "\n");
  if (m.output.contact_sheet && !synth_records.empty()) {
    std::vector<ImageRecord> sample;
    const size_t step = std::max<size_t>(1, synth_records.size() / 24);
    for (size_t i = 0; i < synth_records.size() && sample.size() < 24; i += step) sample.push_back(synth_records[i]);
    WriteImage(out / "contact_sheet.png", MakeContactSheet(sample, out / "JPEGImages"));
  }
}

void MergeShards(const std::vector<fs::path>& shards, const fs::path& out) {
  if (shards.empty()) throw InputError("merge: no shard folders given");
  std::string manifest_text;
  for (const auto& s : shards) {
    const std::string t = ReadFile(s / "manifest.json");
    if (manifest_text.empty()) manifest_text = t;
    else if (t != manifest_text)
      throw InputError(Str((s / "manifest.json").string(), ": made from a different manifest than ",
                           (shards[0] / "manifest.json").string()));
  }
  for (const auto& s : shards) {
    for (const char* sub : {"JPEGImages", "Annotations", "SegmentationObject", "provenance", "align", "skipped", "excluded"}) {
      std::error_code ec;
      if (!fs::is_directory(s / sub, ec)) continue;
      std::vector<fs::path> files;
      for (const auto& e : fs::directory_iterator(s / sub)) files.push_back(e.path());
      std::sort(files.begin(), files.end());
      for (const auto& f : files) {
        const fs::path dst = out / sub / f.filename();
        const std::string bytes = ReadFile(f);
        if (fs::exists(dst, ec)) {
          if (ReadFile(dst) != bytes) throw InputError(Str(f.string(), ": differs from ", dst.string(), " of another shard"));
          continue;
        }
        WriteFileAtomic(dst, bytes);
      }
    }
  }
  json j = json::parse(manifest_text);
  j["output"]["dir"] = ".";
  WriteFileAtomic(out / "manifest.json", j.dump(2) + "\n");
  // Only the augment run's own sections matter here: the effective manifest spells out the
  // default experiment rows, whose sets (train_side, ...) this dataset may not have.
  json for_load = j;
  for_load.erase("experiment");
  const fs::path tmp = out / ".merge-manifest.json";
  WriteFileAtomic(tmp, for_load.dump(2) + "\n");
  ManifestLoadOptions lo;
  lo.check_files = false;
  Manifest m;
  try {
    m = LoadManifest(tmp, lo);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
  fs::remove(tmp);
  m.file = out / "manifest.json";
  m.dir = out;
  FinalizeAugmentation(m, out);
}

}  // namespace viewaug
