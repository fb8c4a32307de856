#include "augment/pipeline/benchmark_gen.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "augment/mesh/import.h"
#include "augment/render/gbuffer.h"
#include "core/color.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/rng.h"
#include "datasets_manifest/voc.h"

namespace viewaug {
namespace {

struct Item {
  std::string set;  // train_side | train_neg | test_pos | test_neg
  int index = 0;    // within the set
  std::string id;   // image id
};

// A crop of a background photo of the output's aspect ratio, random position and scale,
// randomly mirrored, resized to width x height; linear RGB.
cv::Mat BackgroundCrop(const cv::Mat& photo, int width, int height, Rng& rng) {
  const double aspect = static_cast<double>(width) / height;
  double cw = photo.cols, ch = cw / aspect;
  if (ch > photo.rows) ch = photo.rows, cw = ch * aspect;
  const double s = rng.Uniform(0.6, 1.0);
  cw *= s, ch *= s;
  const double x0 = rng.Uniform(0, photo.cols - cw), y0 = rng.Uniform(0, photo.rows - ch);
  cv::Mat crop = photo(cv::Rect(static_cast<int>(x0), static_cast<int>(y0), std::max(1, static_cast<int>(cw)),
                                std::max(1, static_cast<int>(ch))));
  cv::Mat resized;
  cv::resize(crop, resized, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  if (rng.Uniform() < 0.5) cv::flip(resized, resized, 1);
  return BgrToLinearRgb(resized);
}

// Camera degradations of a real photo: a little blur, sensor noise, then 8-bit sRGB.
cv::Mat Degrade(const cv::Mat& linear_rgb, Rng& rng) {
  cv::Mat img = linear_rgb.clone();
  const double sigma = rng.Uniform(0.3, 0.9);
  cv::GaussianBlur(img, img, cv::Size(0, 0), sigma);
  cv::Mat bgr = LinearRgbToBgr(img);
  const double noise = rng.Uniform(1.0, 3.0);
  for (int y = 0; y < bgr.rows; ++y) {
    auto* p = bgr.ptr<cv::Vec3b>(y);
    for (int x = 0; x < bgr.cols; ++x)
      for (int c = 0; c < 3; ++c)
        p[x][c] = cv::saturate_cast<uchar>(p[x][c] + noise * rng.Normal());
  }
  return bgr;
}

// Car paints for repainting the body (the material covering the largest area).
const cv::Vec3f kPaints[] = {{0.60f, 0.02f, 0.02f}, {0.02f, 0.08f, 0.40f}, {0.70f, 0.70f, 0.72f},
                             {0.03f, 0.03f, 0.03f}, {0.85f, 0.85f, 0.85f}, {0.05f, 0.25f, 0.08f},
                             {0.75f, 0.45f, 0.02f}, {0.30f, 0.30f, 0.32f}, {0.45f, 0.04f, 0.25f}};

int LargestMaterial(const Mesh& m) {
  std::vector<double> area(m.materials.size(), 0.0);
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const auto& tri = m.triangles[t];
    const Eigen::Vector3f a = m.positions[tri[0]], b = m.positions[tri[1]], c = m.positions[tri[2]];
    area[m.material_ids[t]] += 0.5 * (b - a).cross(c - a).norm();
  }
  return static_cast<int>(std::max_element(area.begin(), area.end()) - area.begin());
}

struct Shared {
  const GeneratedDatasetSpec* spec;
  std::vector<std::shared_ptr<const Mesh>> meshes;
  std::vector<cv::Mat> backgrounds;  // 8-bit BGR
};

// Renders one positive image; returns its record (and writes image + mask).
ImageRecord MakePositive(const Shared& sh, const Item& item, const fs::path& root, uint64_t seed,
                         const GenerateOptions& o) {
  const auto& spec = *sh.spec;
  Rng rng(DeriveSeed(seed, "generate:" + item.set, item.index));
  const size_t mi = rng.UniformInt(sh.meshes.size());
  Mesh mesh = *sh.meshes[mi];
  const Eigen::Vector3f stretch(rng.Uniform(0.95, 1.05), rng.Uniform(0.95, 1.05), rng.Uniform(0.95, 1.05));
  mesh.Stretch(stretch);
  if (!mesh.materials.empty()) {
    Material& body = mesh.materials[LargestMaterial(mesh)];
    if (body.texture < 0) {
      const cv::Vec3f p = kPaints[rng.UniformInt(std::size(kPaints))];
      body.kd = Eigen::Vector3f(p[0], p[1], p[2]);
    }
  }
  const std::string envmap = spec.envmaps[rng.UniformInt(spec.envmaps.size())];
  const double env_rot = rng.Uniform(0, 360);
  const cv::Mat background = BackgroundCrop(sh.backgrounds[rng.UniformInt(sh.backgrounds.size())],
                                            spec.width, spec.height, rng);
  ViewParams v;
  if (item.set == "train_side") {
    v.azimuth = (rng.Uniform() < 0.5 ? 90.0 : 270.0) + rng.Uniform(-8, 8);
    v.elevation = rng.Uniform(0, 8);
  } else if (item.set == "train_full") {
    // Photographer's viewpoints: a canonical azimuth (front, side, rear, side) with a little
    // spread, elevation half-normal with sigma 8 degrees.
    v.azimuth = 90.0 * static_cast<double>(rng.UniformInt(4)) + 12.0 * rng.Normal();
    v.elevation = std::min(60.0, std::fabs(8.0 * rng.Normal()));
  } else {
    v.azimuth = rng.Uniform(0, 360);
    v.elevation = rng.Uniform(0, 60);
  }
  v.focal_mm = rng.Uniform(35, 85);
  v.roll = rng.Uniform(-4, 4);
  const double fraction = rng.Uniform(0.4, 0.75);  // projected size / image width
  v.distance = std::max(1.2, v.focal_mm / kSensorWidthMm / fraction);
  v.shift_x = rng.Uniform(-0.08, 0.08);
  v.shift_y = rng.Uniform(-0.05, 0.05);

  const BoundingBox bb = mesh.Bounds();
  const Eigen::Vector3d target = bb.Center().cast<double>();
  RenderScene scene(std::move(mesh));
  // Move the camera back until the object is fully inside the image with a margin.
  Camera cam;
  RenderOptions geo;
  geo.shade = false;
  geo.ao_samples = 0;
  for (int attempt = 0;; ++attempt) {
    cam = CameraFromView(v, target, spec.width, spec.height);
    const GBuffer g = Render(scene, cam.Scaled(0.25), geo);
    cv::Rect r = cv::boundingRect(g.mask);
    const bool inside = r.area() > 0 && r.x >= 2 && r.y >= 2 && r.x + r.width <= g.mask.cols - 2 &&
                        r.y + r.height <= g.mask.rows - 2;
    if (inside || attempt >= 12) break;
    v.distance *= 1.15;
    v.shift_x *= 0.7;
    v.shift_y *= 0.7;
  }
  RenderOptions ro;
  ro.photo = true;
  ro.envmap = envmap;
  ro.envmap_rotation_deg = env_rot;
  ro.ao_samples = o.ao_samples;
  ro.supersample = o.supersample;
  ro.seed = DeriveSeed(seed, "render:" + item.id);
  const GBuffer g = Render(scene, cam, ro);

  // Expose the object like the photo: scale radiance so its mean luminance is plausible.
  double lum = 0, cover = 0;
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) {
      const float a = g.alpha.at<float>(y, x);
      if (a <= 0) continue;
      const cv::Vec3f L = g.radiance.at<cv::Vec3f>(y, x);
      lum += 0.2126 * L[0] + 0.7152 * L[1] + 0.0722 * L[2];
      cover += a;
    }
  const double exposure = cover > 0 && lum > 0 ? rng.Uniform(0.12, 0.3) / (lum / cover) : 1.0;
  cv::Mat img(g.height(), g.width(), CV_32FC3);
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) {
      const float a = g.alpha.at<float>(y, x), s = g.shadow.at<float>(y, x);
      img.at<cv::Vec3f>(y, x) = g.radiance.at<cv::Vec3f>(y, x) * static_cast<float>(exposure) +
                                background.at<cv::Vec3f>(y, x) * ((1.0f - a) * (1.0f - s));
    }
  WriteImage(root / "JPEGImages" / (item.id + ".jpg"), Degrade(img, rng), 85);
  cv::Mat mask = g.mask.clone();  // 1 on the object
  WriteImage(root / "SegmentationObject" / (item.id + ".png"), mask);

  ImageRecord rec;
  rec.id = item.id;
  rec.filename = item.id + ".jpg";
  rec.width = spec.width;
  rec.height = spec.height;
  rec.segmented = true;
  Object obj;
  obj.name = spec.class_name;
  obj.pose = PoseFromAzimuth(v.azimuth);
  const cv::Rect r = cv::boundingRect(mask);
  obj.truncated = r.x == 0 || r.y == 0 || r.x + r.width == mask.cols || r.y + r.height == mask.rows;
  obj.box = {static_cast<double>(r.x + 1), static_cast<double>(r.y + 1),
             static_cast<double>(r.x + r.width), static_cast<double>(r.y + r.height)};
  obj.viewpoint = ViewFromCamera(cam, target);
  obj.shape = ShapeRef{spec.models[mi], stretch.cast<double>()};
  rec.objects.push_back(obj);
  return rec;
}

ImageRecord MakeNegative(const Shared& sh, const Item& item, const fs::path& root, uint64_t seed) {
  const auto& spec = *sh.spec;
  Rng rng(DeriveSeed(seed, "generate:" + item.set, item.index));
  const cv::Mat background = BackgroundCrop(sh.backgrounds[rng.UniformInt(sh.backgrounds.size())],
                                            spec.width, spec.height, rng);
  const double exposure = rng.Uniform(0.7, 1.3);
  WriteImage(root / "JPEGImages" / (item.id + ".jpg"), Degrade(background * exposure, rng), 85);
  ImageRecord rec;
  rec.id = item.id;
  rec.filename = item.id + ".jpg";
  rec.width = spec.width;
  rec.height = spec.height;
  return rec;
}

std::string StampOf(const GeneratedDatasetSpec& s, const GenerateOptions& o) {
  nlohmann::json j = {{"models", s.models}, {"envmaps", s.envmaps}, {"backgrounds", s.backgrounds},
                      {"class", s.class_name}, {"size", {s.width, s.height}}, {"train_side", s.train_side}, {"train_full", s.train_full},
                      {"train_neg", s.train_neg}, {"test_pos", s.test_pos}, {"test_neg", s.test_neg},
                      {"rare_elevation", s.rare_elevation}, {"seed", o.seed}, {"ao_samples", o.ao_samples},
                      {"supersample", o.supersample}, {"generator", 1}};
  return j.dump(2) + "\n";
}

}  // namespace

bool GenerateOptions::Check(std::string* why) const {
  if (supersample != 1 && supersample != 2) return *why = Str("supersample ", supersample, " is not 1 or 2"), false;
  if (ao_samples < 0) return *why = Str("ao_samples ", ao_samples, " is negative"), false;
  return true;
}

int GenerateBenchmark(const GeneratedDatasetSpec& spec, const fs::path& root, const GenerateOptions& o) {
  std::string why;
  VA_CHECK(o.Check(&why), why);
  const fs::path stamp = root / "generated.json";
  const std::string expected = StampOf(spec, o);
  std::error_code ec;
  if (fs::exists(stamp, ec) && ReadFile(stamp) == expected) {
    LogInfo("benchmark in ", root.string(), " is up to date; reusing it");
    return 0;
  }
  if (spec.models.empty() || spec.envmaps.empty() || spec.backgrounds.empty())
    throw InputError(Str(root.string(), ": a generated dataset needs models, light probes and backgrounds"));

  Shared sh;
  sh.spec = &spec;
  MeshCache cache;
  for (const auto& m : spec.models) sh.meshes.push_back(cache.Get(m));
  for (const auto& b : spec.backgrounds) sh.backgrounds.push_back(ReadImage(b));
  for (const auto& e : spec.envmaps)
    if (!fs::is_regular_file(e, ec)) throw InputError(Str(e, ": light probe not found"));

  std::vector<Item> items;
  int next = 0;
  for (auto [set, count] : {std::pair<const char*, int>{"train_side", spec.train_side},
                            {"train_full", spec.train_full}, {"train_neg", spec.train_neg},
                            {"test_pos", spec.test_pos}, {"test_neg", spec.test_neg}}) {
    for (int i = 0; i < count; ++i) {
      char id[16];
      std::snprintf(id, sizeof id, "%06d", next++);
      items.push_back({set, i, id});
    }
  }
  fs::remove(stamp, ec);
  std::vector<ImageRecord> records(items.size());
  Progress progress("generate benchmark", static_cast<int64_t>(items.size()), o.quiet);
  ParallelFor(0, static_cast<int64_t>(items.size()), [&](int64_t i) {
    const Item& it = items[i];
    const bool positive = it.set == "train_side" || it.set == "train_full" || it.set == "test_pos";
    records[i] = positive ? MakePositive(sh, it, root, o.seed, o) : MakeNegative(sh, it, root, o.seed);
    progress.Add();
  });
  progress.Finish();

  std::map<std::string, std::vector<ImageRecord>> sets;
  for (size_t i = 0; i < items.size(); ++i) {
    const std::string& s = items[i].set;
    sets[s].push_back(records[i]);
    if (s == "test_pos" || s == "test_neg") sets["test"].push_back(records[i]);
    const bool rare = s == "test_pos" && records[i].objects[0].viewpoint->elevation >= spec.rare_elevation;
    if (s == "test_neg" || rare) sets["test_rare"].push_back(records[i]);
    if (s == "test_neg" || (s == "test_pos" && !rare)) sets["test_common"].push_back(records[i]);
  }
  for (const auto& name : GeneratedSetNames()) {
    WriteVocDataset(root, name, sets[name], {spec.class_name});
  }
  std::vector<std::string> all_segmented;
  for (const auto& r : records)
    if (r.segmented) all_segmented.push_back(r.id);
  WriteFileAtomic(root / "ImageSets" / "Segmentation" / "all.txt", [&] {
    std::string s;
    for (const auto& id : all_segmented) s += id + "\n";
    return s;
  }());
  WriteFileAtomic(stamp, expected);
  return static_cast<int>(items.size());
}

}  // namespace viewaug
