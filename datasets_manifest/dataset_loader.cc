#include "datasets_manifest/dataset_loader.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <tuple>

#include "core/error.h"
#include "core/log.h"
#include "core/parallel.h"
#include "datasets_manifest/dataset_text.h"

namespace viewaug {

bool DatasetLoadOptions::Check(std::string* why) const {
  if (!voc.Check(why) || !pascal3d.Check(why)) return false;
  if (!(min_box_overlap > 0 && min_box_overlap <= 1)) {
    if (why) *why = Str("DatasetLoadOptions.min_box_overlap ", min_box_overlap, " must be in (0, 1]");
    return false;
  }
  return true;
}

fs::path Pascal3dCadPath(const fs::path& root, const std::string& cls, int index) {
  char name[32];
  std::snprintf(name, sizeof name, "%02d.off", index);
  return root / "CAD" / cls / name;
}

namespace {

constexpr const char* kSuffix = "_pascal";

// The classes with a folder, sorted (options.classes, or every <x>_pascal folder).
std::vector<std::string> ClassFolders(const DatasetSpec& d, const DatasetLoadOptions& options) {
  const fs::path ann = d.pascal3d / "Annotations";
  std::error_code ec;
  if (!fs::is_directory(ann, ec))
    throw InputError(Str(ann.string(), ": not a Pascal3D+ root (no Annotations folder; dataset '", d.name, "')"));
  std::vector<std::string> classes = options.classes.empty() ? Pascal3dClassFolders(ann) : options.classes;
  std::sort(classes.begin(), classes.end());
  classes.erase(std::unique(classes.begin(), classes.end()), classes.end());
  for (const auto& c : classes) {
    const fs::path dir = ann / (c + kSuffix);
    if (!fs::is_directory(dir, ec))
      throw InputError(Str(dir.string(), ": no Pascal3D+ class folder for class '", c, "' (dataset '", d.name, "')"));
  }
  return classes;
}

std::string BoxText(const Box& b) {
  return Str("bbox [", FormatNumber(b.xmin), " ", FormatNumber(b.ymin), " ", FormatNumber(b.xmax), " ",
             FormatNumber(b.ymax), "]");
}

// What one image contributes (filled in parallel, merged in set order).
struct ImageResult {
  std::string error;
  DatasetLoadReport report;
};

void AttachRecords(const DatasetSpec& d, const std::vector<std::string>& classes, const DatasetLoadOptions& options,
                   ImageRecord* image, ImageResult* out) {
  DatasetLoadReport& rep = out->report;
  for (const std::string& cls : classes) {
    std::vector<int> voc;  // indices of the image's objects of class cls
    for (int i = 0; i < static_cast<int>(image->objects.size()); ++i)
      if (image->objects[i].name == cls) voc.push_back(i);
    // Only the records' viewpoints count for the classes they cover.
    for (int i : voc) image->objects[i].viewpoint.reset();
    const fs::path file = d.pascal3d / "Annotations" / (cls + kSuffix) / (image->id + ".mat");
    std::error_code ec;
    if (!fs::exists(file, ec)) {
      rep.voc_without_record += static_cast<int>(voc.size());
      continue;
    }
    const Pascal3dRecord rec = ReadPascal3dRecord(file, options.pascal3d);
    ++rep.records;
    if (rec.width != image->width || rec.height != image->height)
      throw InputError(Str(file.string(), ": record.size ", rec.width, "x", rec.height, " differs from the VOC annotation's ",
                           image->width, "x", image->height, " (image ", image->id, ")"));
    std::vector<int> mine;  // the record's objects of class cls
    for (int k = 0; k < static_cast<int>(rec.objects.size()); ++k) {
      if (rec.objects[k].cls != cls) continue;
      if (!rec.objects[k].viewpoint)
        throw InputError(Str(file.string(), ": record.objects(", k + 1, "): field 'viewpoint' is missing or empty (an object ",
                             "of the folder's class '", cls, "' needs one; distance 0 marks it not annotated)"));
      mine.push_back(k);
    }
    // Greedy one-to-one matching, best overlap first; ties by record then VOC order.
    std::vector<std::tuple<double, int, int>> pairs;
    for (int k : mine)
      for (int i : voc) {
        const double iou = BoxOverlap(rec.objects[k].bbox, image->objects[i].box);
        if (iou >= options.min_box_overlap) pairs.emplace_back(-iou, k, i);
      }
    std::sort(pairs.begin(), pairs.end());
    std::vector<int> voc_match(image->objects.size(), -1), rec_match(rec.objects.size(), -1);
    for (const auto& [neg_iou, k, i] : pairs) {
      if (voc_match[i] >= 0 || rec_match[k] >= 0) continue;
      voc_match[i] = k;
      rec_match[k] = i;
    }
    for (int k : mine)
      if (rec_match[k] < 0)
        rep.unmatched.push_back(Str(file.string(), ": record.objects(", k + 1, ") (", cls, ", ",
                                    BoxText(rec.objects[k].bbox), ") matches no VOC object of image ", image->id));
    for (int i : voc) {
      const int k = voc_match[i];
      if (k < 0) {
        ++rep.voc_without_record;
        continue;
      }
      ++rep.matched;
      const Pascal3dObject& p = rec.objects[k];
      Object& o = image->objects[i];
      if (p.viewpoint->distance > 0) {
        o.viewpoint = Pascal3dToView(*p.viewpoint, rec.width, rec.height, options.pascal3d);
        ++rep.viewpoints;
      } else {
        ++rep.not_annotated;
      }
      if (p.shape) {
        o.shape = p.shape;
      } else if (p.cad_index && *p.cad_index >= 1 && *p.cad_index < 100 && *p.cad_index == std::floor(*p.cad_index)) {
        const fs::path cad = Pascal3dCadPath(d.pascal3d, cls, static_cast<int>(*p.cad_index));
        if (fs::is_regular_file(cad, ec)) {
          o.shape = ShapeRef{cad.string(), Eigen::Vector3d::Ones()};
          ++rep.cad_models;
        }
      }
    }
  }
}

}  // namespace

VocDataset LoadDataset(const DatasetSpec& d, const std::string& set, const DatasetLoadOptions& options,
                       DatasetLoadReport* report) {
  std::string why;
  if (!options.Check(&why)) throw InputError(why);
  VocDataset ds = LoadVocDataset(d.root, set, options.voc);
  DatasetLoadReport total;
  if (d.format == "pascal3d") {
    const std::vector<std::string> classes = ClassFolders(d, options);
    const int64_t n = static_cast<int64_t>(ds.images.size());
    std::vector<ImageResult> results(n);
    // Each image touches only its own record and result, so the outcome (and the first error
    // in set order) does not depend on the thread count.
    ParallelFor(0, n, [&](int64_t i) {
      try {
        AttachRecords(d, classes, options, &ds.images[i], &results[i]);
      } catch (const InputError& e) {
        results[i].error = e.what();
      }
    });
    for (const auto& r : results) {
      if (!r.error.empty()) throw InputError(r.error);
      total.records += r.report.records;
      total.matched += r.report.matched;
      total.viewpoints += r.report.viewpoints;
      total.not_annotated += r.report.not_annotated;
      total.cad_models += r.report.cad_models;
      total.voc_without_record += r.report.voc_without_record;
      total.unmatched.insert(total.unmatched.end(), r.report.unmatched.begin(), r.report.unmatched.end());
    }
    // The likely mistake: a VOC 2007 root (ids 000005, ...) with Pascal3D+, whose PASCAL records
    // are named by VOC 2012 train/val ids (2008_000027, ...).
    if (total.records == 0 && total.voc_without_record > 0)
      LogWarning(d.pascal3d.string(), ": no Pascal3D+ record names an image of set ", set, " of ", d.root.string(),
                 " (its ", total.voc_without_record, " objects get no viewpoint); Pascal3D+ annotates PASCAL VOC 2012 "
                 "train/val images (ids like 2008_000027)");
    if (total.not_annotated > 0)
      LogInfo(d.pascal3d.string(), ": set ", set, ": ", total.not_annotated,
              " Pascal3D+ objects have distance 0 (not annotated) and get no viewpoint");
    if (options.warn_unmatched && !total.unmatched.empty())
      LogWarning(d.pascal3d.string(), ": set ", set, ": ", total.unmatched.size(),
                 " Pascal3D+ objects match no VOC object (left out), the first: ", total.unmatched[0]);
  }
  if (report) *report = std::move(total);
  return ds;
}

void ClaimImageId(std::map<std::string, std::string>* owners, const std::string& id, const std::string& dataset,
                  const std::string& what) {
  const auto [it, fresh] = owners->emplace(id, dataset);
  if (!fresh && it->second != dataset)
    throw InputError(Str(what, ": image id '", id, "' is in dataset '", it->second, "' and in dataset '", dataset,
                         "'; files and results are named by image id, so the datasets read together need distinct "
                         "ids (rename one's images, or run them separately)"));
}

}  // namespace viewaug
