#include "experiment/pilot.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "augment/pipeline/align_setup.h"
#include "augment/mesh/import.h"
#include "augment/mesh/parts.h"
#include "augment/pipeline/augment.h"
#include "augment/pipeline/instances.h"
#include "augment/render/gbuffer.h"
#include "augment/synth/synth.h"
#include "core/color.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/rng.h"
#include "datasets_manifest/dataset_loader.h"
#include "datasets_manifest/voc.h"

namespace viewaug {

using nlohmann::json;

bool PilotOptions::Check(std::string* why) const {
  if (!std::isfinite(disocclude_radius) || disocclude_radius < 0) {
    if (why) *why = Str("disocclude_radius: ", disocclude_radius, " is not a finite number >= 0");
    return false;
  }
  return true;
}

namespace {

// One object to replace: its index in the record and its aligned scene.
struct Replaced {
  int k = 0;
  ObjectAlignment a;
  std::unique_ptr<RenderScene> scene;
};

// The photo with the union of the objects' model masks inpainted (augment's InpaintMask).
cv::Mat InpaintObjects(const cv::Mat& photo, const std::vector<Replaced>& objs, double radius) {
  RenderOptions geo;
  geo.shade = false;
  geo.ao_samples = 0;
  cv::Mat mask = cv::Mat::zeros(photo.size(), CV_8U);
  for (const auto& o : objs) {
    const cv::Mat m = Render(*o.scene, o.a.camera, geo).mask * 255;
    cv::bitwise_or(mask, m, mask);
  }
  return InpaintMask(photo, mask, radius);
}

double Luminance(const cv::Vec3f& rgb) { return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]; }

// The shaded render of an aligned object as an 8-bit BGR image (black off the model) and its
// 0/255 mask. Radiance is un-premultiplied by alpha and exposed so that its mean linear
// luminance on the mask equals the photo's there: one brightness gain (an HDR probe's absolute
// scale is arbitrary), no colour or location taken from the photo.
void RenderObject(const Replaced& o, const cv::Mat& photo, const RenderOptions& ro, cv::Mat* image, cv::Mat* mask255) {
  const GBuffer g = Render(*o.scene, o.a.camera, ro);
  const cv::Mat photo_lin = BgrToLinearRgb(photo);
  double lr = 0, lp = 0;
  cv::Mat rgb(g.height(), g.width(), CV_32FC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) {
      if (!g.mask.at<uint8_t>(y, x)) continue;
      const float a = g.alpha.at<float>(y, x);
      const cv::Vec3f L = a > 1e-6f ? g.radiance.at<cv::Vec3f>(y, x) / a : cv::Vec3f(0, 0, 0);
      rgb.at<cv::Vec3f>(y, x) = L;
      lr += Luminance(L);
      lp += Luminance(photo_lin.at<cv::Vec3f>(y, x));
    }
  if (lr > 0 && lp > 0) rgb *= lp / lr;
  *image = LinearRgbToBgr(rgb);
  *mask255 = g.mask * 255;
}

// Updates object k of `rec` to the new object drawn with `mask255`; paints its instance index.
// Throws InputError when the mask is empty.
void SetObject(ImageRecord* rec, const Replaced& o, const cv::Mat& mask255, cv::Mat* index) {
  const cv::Rect rb = cv::boundingRect(mask255);
  if (rb.area() == 0) throw InputError(Str(rec->id, ": object ", o.k, ": the aligned model does not cover the image"));
  Object& obj = rec->objects[o.k];
  obj.box = {static_cast<double>(rb.x + 1), static_cast<double>(rb.y + 1), static_cast<double>(rb.x + rb.width),
             static_cast<double>(rb.y + rb.height)};
  obj.truncated = rb.x == 0 || rb.y == 0 || rb.x + rb.width == mask255.cols || rb.y + rb.height == mask255.rows;
  obj.viewpoint = o.a.view;
  obj.pose = PoseFromAzimuth(o.a.view.azimuth);
  obj.shape = ShapeRef{o.a.shape, o.a.transforms.scale};
  index->setTo(o.k + 1, mask255);
}

struct Source {
  fs::path image;
  fs::path segmentation;  // SegmentationObject/<id>.png (need not exist)
  ImageRecord record;
};

}  // namespace

std::vector<PilotSet> BuildPilotSets(const Manifest& m, const fs::path& out, const fs::path& augmented,
                                     const PilotOptions& o) {
  std::string why;
  if (!o.Check(&why)) throw InputError("pilot options: " + why);
  if (m.classes.empty()) throw InputError("pilot: no classes");
  if (m.experiment.rows.empty()) throw InputError("pilot: no experiment rows (the first row's sets are the pilot's images)");
  // Every object of every manifest class (non-difficult) is rendered / resynthesized.
  auto class_of = [&](const Object& ob) -> const ClassSpec* {
    if (ob.difficult) return nullptr;
    for (const auto& c : m.classes)
      if (c.name == ob.name) return &c;
    return nullptr;
  };
  const fs::path pilot = out / "pilot";
  std::vector<PilotSet> sets(2);
  sets[0].name = kPilotRendered;
  sets[1].name = kPilotResynthesized;
  for (auto& s : sets) s.root = pilot / s.name;

  // The images: the first row's real training sets, first occurrence of an id.
  std::vector<Source> sources;
  std::set<std::string> seen;
  for (const auto& t : m.experiment.rows[0].train) {
    const SetRef ref = m.ParseSetRef(t);
    const VocDataset ds = LoadDataset(m.Dataset(ref.dataset), ref.set, DatasetLoadOptionsFor(m));
    for (const auto& r : ds.images) {
      bool has = false;
      for (const auto& ob : r.objects) has |= class_of(ob) != nullptr;
      if (has && seen.insert(r.id).second) sources.push_back({ds.ImagePath(r), ds.SegmentationPath(r.id), r});
    }
  }

  // Where each alignment comes from; an aligner only when some are missing.
  auto align_file = [&](const std::string& id, int k, bool* found) {
    const std::string name = Str(id, "_", k, ".json");
    std::error_code ec;
    *found = true;
    // An alignment of another aligner version (augment.h: MadeByThisAligner) is made again.
    auto current = [&](const fs::path& f) {
      if (!fs::exists(f, ec)) return false;
      try {
        return MadeByThisAligner(json::parse(ReadFile(f.string())));
      } catch (const std::exception&) {
        return false;  // unreadable: made again (and overwritten, under pilot/align)
      }
    };
    if (!augmented.empty() && current(augmented / "align" / name)) return augmented / "align" / name;
    if (current(pilot / "align" / name)) return pilot / "align" / name;
    *found = false;
    return pilot / "align" / name;
  };
  MeshCache cache;
  Aligner aligner;
  for (const auto& s : sources)
    for (int k = 0; k < static_cast<int>(s.record.objects.size()) && !aligner; ++k) {
      const Object& ob = s.record.objects[k];
      bool found = false;
      if (class_of(ob)) align_file(s.record.id, k, &found);
      if (class_of(ob) && !found) {
        Manifest am = m;  // the augment run's manifest: its shape-view database
        am.alignment.database = AlignDatabasePath(m);  // where build-db put it, not under the augment folder
        am.alignment.lda_stats = AlignStatsPath(m);
        am.output.dir = (augmented.empty() ? out / "augment" : augmented).string();
        aligner = m.alignment.source == AlignSource::kAnnotation ? AnnotationAligner(&cache) : PaperAligner(am);
      }
    }

  const std::string envmap = AlignEnvmap(m);  // the manifest's envmap ("" = blender-data's forest.exr)
  std::vector<std::string> classes;
  for (const auto& c : m.classes) classes.push_back(c.name);
  // done[s][i]: image i is in set s; problem[i]: why image i was left out.
  std::vector<std::array<bool, 2>> done(sources.size(), {false, false});
  std::vector<std::string> problem(sources.size());
  std::vector<ImageRecord> records[2];
  for (auto& r : records) r.resize(sources.size());
  Progress progress("pilot (Rendered, Resynthesized)", static_cast<int64_t>(sources.size()), o.quiet);
  ParallelFor(0, static_cast<int64_t>(sources.size()), [&](int64_t i) {
    const Source& src = sources[i];
    const std::string& id = src.record.id;
    try {
      bool all_done = true;
      for (int s = 0; s < 2; ++s) {
        const fs::path xml = sets[s].root / "Annotations" / (id + ".xml");
        std::error_code ec;
        if (fs::exists(xml, ec)) {
          records[s][i] = ReadVocAnnotation(xml);
          done[i][s] = true;
        } else {
          all_done = false;
        }
      }
      if (all_done) {
        progress.Add();
        return;
      }
      const cv::Mat photo = ReadImage(src.image);
      if (photo.cols != src.record.width || photo.rows != src.record.height)
        throw InputError(Str(id, ": image is ", photo.cols, "x", photo.rows, " but the annotation says ",
                             src.record.width, "x", src.record.height));
      std::vector<Replaced> objs;
      std::optional<InstanceMasks> masks;  // read when an object needs aligning
      for (int k = 0; k < static_cast<int>(src.record.objects.size()); ++k) {
        const Object& ob = src.record.objects[k];
        const ClassSpec* cls = class_of(ob);
        if (!cls) continue;
        Replaced r;
        r.k = k;
        bool found = false;
        const fs::path file = align_file(id, k, &found);
        if (found) {
          r.a = AlignmentFromJson(json::parse(ReadFile(file)), file.string());
        } else {
          // The question augment asks: the other instances excluded, the instance's own mask.
          if (!masks) masks = LoadInstanceMasks(src.segmentation, src.record);
          r.a = aligner(AlignRequest{photo, src.record, k, *cls, OtherInstancesMask(*masks, k),
                                     masks->segmented ? masks->masks.at(k) : cv::Mat()});
          WriteFileAtomic(file, StoredAlignmentJson(r.a).dump(2) + "\n");
        }
        if (r.a.camera.width != photo.cols || r.a.camera.height != photo.rows)
          throw InputError(Str(file.string(), ": camera is ", r.a.camera.width, "x", r.a.camera.height,
                               ", the photo ", photo.cols, "x", photo.rows));
        // The scene as augment builds it (the part matrices refer to the alignment's segmentation).
        Mesh mesh = *cache.Get(r.a.shape);
        if (!r.a.transforms.parts.empty()) {
          PartOptions po;
          po.num_parts = std::max(1, r.a.parts_k);
          SegmentParts(&mesh, po);
        }
        r.scene = std::make_unique<RenderScene>(std::move(mesh));
        if (!r.a.transforms.parts.empty() && static_cast<int>(r.a.transforms.parts.size()) != r.scene->num_parts())
          throw InputError(Str(file.string(), ": ", r.a.transforms.parts.size(), " part transforms for a shape with ",
                               r.scene->num_parts(), " parts"));
        r.scene->SetTransforms(r.a.transforms);
        objs.push_back(std::move(r));
      }
      const cv::Mat background = InpaintObjects(photo, objs, m.synthesis.inpaint_radius);
      for (int s = 0; s < 2; ++s) {
        if (done[i][s]) continue;
        ImageRecord rec = src.record;
        rec.segmented = true;
        cv::Mat image = background.clone();
        cv::Mat index = cv::Mat::zeros(photo.size(), CV_8U);
        for (const auto& r : objs) {
          const uint64_t seed = DeriveSeed(DeriveSeed(m.seed, s == 0 ? "pilot-rendered" : "pilot-resynthesized"), id, r.k);
          RenderOptions ro;
          ro.envmap_rotation_deg = m.render.envmap_rotation;
          ro.ao_samples = m.render.ao_samples;
          ro.supersample = m.render.supersample ? 2 : 1;
          ro.seed = seed;
          cv::Mat fg, mask;
          if (s == 0) {
            ro.envmap = envmap;
            RenderObject(r, photo, ro, &fg, &mask);
          } else {
            // As augment's synthesis input, with the target = the photo's own camera.
            ro.envmap = m.render.envmap;
            SynthesisInput in;
            in.photo = photo;
            in.scene = r.scene.get();
            in.source = r.a.camera;
            in.target = r.a.camera;
            in.render = ro;
            in.disocclude_object = o.disocclude_radius;
            const SynthesisResult res = Synthesize(in, m.synthesis);
            fg = res.image;
            mask = res.mask;
          }
          image = AlphaComposite(fg, mask, image, m.composite.soft_edge_px);
          SetObject(&rec, r, mask, &index);
        }
        const PilotSet& set = sets[s];
        WriteImage(set.root / "JPEGImages" / rec.filename, image, m.composite.jpeg_quality);
        WriteImage(set.root / "SegmentationObject" / (id + ".png"), index);
        WriteVocAnnotation(set.root / "Annotations" / (id + ".xml"), rec);  // last: marks the image done
        records[s][i] = rec;
        done[i][s] = true;
      }
    } catch (const InputError& e) {
      problem[i] = e.what();
    }
    progress.Add();
  });
  progress.Finish();

  json summary = json::object();
  for (int s = 0; s < 2; ++s) {
    std::vector<ImageRecord> recs;
    json skipped = json::array();
    for (size_t i = 0; i < sources.size(); ++i) {
      if (done[i][s]) {
        recs.push_back(records[s][i]);
      } else {
        sets[s].skipped.push_back(Str(sources[i].record.id, ": ", problem[i]));
        skipped.push_back({{"image", sources[i].record.id}, {"reason", problem[i]}});
      }
    }
    sets[s].images = static_cast<int>(recs.size());
    if (recs.empty())
      throw InputError(Str("pilot ", sets[s].name, ": no image could be made",
                           sources.empty() ? " (the first experiment row's sets hold no object of the class)"
                                           : Str("; first problem: ", sets[s].skipped[0])));
    WriteVocDataset(sets[s].root, kPilotSet, recs, classes);
    summary[sets[s].name] = {{"images", recs.size()}, {"skipped", skipped}};
    for (const auto& p : sets[s].skipped) LogWarning("pilot ", sets[s].name, ": skipped ", p);
  }
  summary["source_images"] = sources.size();
  summary["disocclude_radius"] = o.disocclude_radius;
  summary["synthesis_method"] = EnumName(m.synthesis.method);
  WriteFileAtomic(pilot / "summary.json", summary.dump(2) + "\n");
  return sets;
}

std::string PilotMarkdown(const std::vector<ExperimentResultRow>& rows, const std::string& real_row) {
  std::vector<ExperimentResultRow> table;
  bool any_pilot = false;
  // Table 1's row order: the real side views, Rendered, Resynthesized.
  for (const std::string& name : {real_row, std::string(kPilotRendered), std::string(kPilotResynthesized)})
    for (const auto& r : rows)
      if (r.train == name) {
        table.push_back(r);
        any_pilot |= name != real_row;
      }
  if (!any_pilot) return "";
  // ResultsMarkdown's tables under this section's title, its "## " headings one level down.
  const std::string md = ResultsMarkdown(table);
  std::string out = "# Pilot study (the paper's Table 1): real side views, rendered CAD models, resynthesized objects\n";
  size_t begin = md.find('\n') + 1;  // past its title
  while (begin < md.size()) {
    size_t end = md.find('\n', begin);
    end = end == std::string::npos ? md.size() : end + 1;
    if (md.compare(begin, 3, "## ") == 0) out += "#";
    out.append(md, begin, end - begin);
    begin = end;
  }
  return out;
}

}  // namespace viewaug
