// The dataset-level files of an augment output folder (sets, originals, COCO / YOLO / Pascal3D+,
// summary, contact sheet), made from the items on disk, and the merge of shard folders.
#include <algorithm>
#include <map>
#include <set>

#include "augment/pipeline/augment.h"
#include "augment/pipeline/contact_sheet.h"
#include "augment/pipeline/instances.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "datasets_manifest/coco.h"
#include "datasets_manifest/dataset_loader.h"
#include "datasets_manifest/pascal3d.h"
#include "datasets_manifest/voc.h"
#include "datasets_manifest/yolo.h"

namespace viewaug {

using nlohmann::json;

namespace {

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

// Removes the regular files of `dir` (not recursing) whose name (by_stem: stem) is not in
// `keep`: what an earlier run wrote there for images the output no longer holds.
void PruneStale(const fs::path& dir, const std::set<std::string>& keep, bool by_stem) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return;
  std::vector<fs::path> stale;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file(ec)) continue;
    if (!keep.count(by_stem ? e.path().stem().string() : e.path().filename().string())) stale.push_back(e.path());
  }
  for (const auto& f : stale) fs::remove(f, ec);
}

}  // namespace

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
  // A requested format's folder holds this output's images only: an earlier run's files of
  // views removed since (a skipped or excluded object, a smaller views.count) go.
  std::set<std::string> all_ids, all_files;
  for (const auto& r : all) all_ids.insert(r.id), all_files.insert(r.filename);
  for (const auto& f : m.output.formats) {
    if (f == "yolo") {
      PruneStale(out / "yolo" / "labels", all_ids, true);
      PruneStale(out / "yolo" / "images", all_files, false);
    }
    if (f == "pascal3d") {
      const fs::path ann = out / "PASCAL3D" / "Annotations";
      for (const std::string& cls : Pascal3dClassFolders(ann)) {
        std::set<std::string> keep;  // the records WritePascal3dRecords writes for cls
        if (std::find(classes.begin(), classes.end(), cls) != classes.end())
          for (const auto& r : all)
            if (std::any_of(r.objects.begin(), r.objects.end(), [&](const Object& o) { return o.name == cls; }))
              keep.insert(r.id);
        PruneStale(ann / (cls + "_pascal"), keep, true);
      }
    }
  }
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
  // The front/rear vote (front_rear_vote.json): per class, the objects that voted and those turned.
  json vote = json::object();
  std::error_code vec;
  if (fs::exists(out / "front_rear_vote.json", vec)) {
    const json v = json::parse(ReadFile(out / "front_rear_vote.json"));
    for (auto it = v.begin(); it != v.end(); ++it)
      vote[it.key()] = {{"objects", it.value().value("objects", 0)}, {"turned", it.value().value("turned", 0)}};
  }
  json summary = {{"synthetic_images", synth_ids.size()}, {"images", all.size()},
                        {"sets", [&] {
                           json s = json::array();
                           for (const auto& ref : m.augment_sets) s.push_back(ref.set + "+" + m.output.synth_set);
                           return s;
                         }()},
                        {"skipped", skipped},
                        {"excluded_sources", excluded},
                        {"classes", classes},
                        {"method", EnumName(m.synthesis.method)},
                        {"views_per_object", m.views.count}};
  if (!vote.empty()) summary["front_rear_vote"] = vote;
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
  // Every folder an augment output of the same manifest, not --align-only, not the output
  // folder; together shards 0 .. N-1 of one N, each once.
  std::string manifest_text;
  std::error_code ec;
  const fs::path out_c = fs::weakly_canonical(out, ec);
  int n = -1;
  std::map<int, fs::path> seen;
  for (const auto& s : shards) {
    if (!fs::is_directory(s, ec) || !fs::exists(s / "manifest.json", ec))
      throw InputError(Str(s.string(), ": not an augment output folder (no manifest.json)"));
    if (fs::weakly_canonical(s, ec) == out_c)
      throw InputError(Str("merge: the output folder ", out.string(), " is one of the shards"));
    if (fs::exists(s / kAlignOnlyMarker, ec))
      throw InputError(Str(s.string(), ": made with --align-only (alignments, no views): run its shard again without "
                           "--align-only (with --align-from the shards) before merging"));
    const std::string t = ReadFile(s / "manifest.json");
    if (manifest_text.empty()) manifest_text = t;
    else if (t != manifest_text)
      throw InputError(Str((s / "manifest.json").string(), ": made from a different manifest than ",
                           (shards[0] / "manifest.json").string()));
    int k = 0, count = 1;
    if (fs::exists(s / kShardFile, ec)) {
      try {
        const json j = json::parse(ReadFile(s / kShardFile));
        k = j.at("shard").get<int>();
        count = j.at("num_shards").get<int>();
      } catch (const json::exception& e) {
        throw InputError(Str((s / kShardFile).string(), ": unreadable (", e.what(), ")"));
      }
    }
    if (n < 0) n = count;
    if (count != n)
      throw InputError(Str(s.string(), ": shard ", k, " of ", count, ", but ", shards[0].string(), " is of ", n,
                           " shards"));
    const auto [it, fresh] = seen.emplace(k, s);
    if (!fresh)
      throw InputError(Str(s.string(), ": shard ", k, " of ", n, " again (", it->second.string(), " is that shard)"));
  }
  std::string missing;
  for (int k = 0; k < n; ++k)
    if (!seen.count(k)) missing += Str(missing.empty() ? "" : ", ", k);
  if (!missing.empty())
    throw InputError(Str("merge: shard(s) ", missing, " of ", n, " missing: give every shard's folder"));
  // Each file once: a file two shards hold (an image's original, an alignment both needed, the
  // front/rear vote's report, which every shard makes alike) must be the same bytes.
  auto copy_once = [&](const fs::path& f, const fs::path& dst) {
    std::error_code ec;
    const std::string bytes = ReadFile(f);
    if (fs::exists(dst, ec)) {
      if (ReadFile(dst) != bytes) throw InputError(Str(f.string(), ": differs from ", dst.string(), " of another shard"));
      return;
    }
    WriteFileAtomic(dst, bytes);
  };
  for (const auto& s : shards) {
    for (const char* sub : {"JPEGImages", "Annotations", "SegmentationObject", "provenance", "align", "skipped", "excluded"}) {
      if (!fs::is_directory(s / sub, ec)) continue;
      std::vector<fs::path> files;
      for (const auto& e : fs::directory_iterator(s / sub)) files.push_back(e.path());
      std::sort(files.begin(), files.end());
      for (const auto& f : files) copy_once(f, out / sub / f.filename());
    }
    if (fs::exists(s / "front_rear_vote.json", ec)) copy_once(s / "front_rear_vote.json", out / "front_rear_vote.json");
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
    fs::remove(tmp, ec);
    throw;
  }
  fs::remove(tmp);
  m.file = out / "manifest.json";
  m.dir = out;
  FinalizeAugmentation(m, out);
}

}  // namespace viewaug
