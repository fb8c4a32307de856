// viewaug align MANIFEST --out DIR [--set NAME] [--limit N] [--db FILE] [--stages LIST]
// The on-line phase of 2D-to-3D alignment (paper Sec. 4.2) for every object of the manifest's
// augment sets (or --set) whose class has CAD models: writes DIR/<image_id>_<object_index>.json
// (augment/align/align.h, AlignmentResultToJson), DIR/<id>_<k>_overlay.png (normal-shaded mesh over
// the photo) and DIR/<id>_<k>_mask.png (the aligned shape's mask, photo size, 0/255).
// Objects are aligned in parallel; a failing object is reported and skipped (exit 1 at the end).
#include <filesystem>
#include <iostream>
#include <mutex>

#include "apps/viewaug/commands/cli_util.h"
#include "augment/align/align.h"
#include "augment/pipeline/align_setup.h"
#include "augment/pipeline/augment.h"
#include "core/error.h"
#include "core/io.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "datasets_manifest/dataset_loader.h"
#include "datasets_manifest/manifest.h"
#include "datasets_manifest/voc.h"

namespace viewaug::cli {

int RunAlign(const Args& args) {
  CLI::App app{"Align CAD shapes to the objects of a manifest's augment sets (coarse, fine, per part)",
               "viewaug align"};
  std::string manifest_path, out, set_name, db_path;
  int limit = 0;
  bool no_fine = false, no_part = false;
  CommonOptions common;
  app.add_option("manifest", manifest_path, "Manifest (JSON)")->required();
  app.add_option("--out", out, "Output folder")->required();
  app.add_option("--set", set_name, "Only this set (SET or DATASET:SET) instead of sets.augment");
  app.add_option("--limit", limit, "At most N objects per set (0 = all)");
  app.add_option("--db", db_path, "Shape-view database (default: alignment.database or OUTPUT/shapeview.db)");
  app.add_flag("--no-fine", no_fine, "Stop after the coarse alignment");
  app.add_flag("--no-part", no_part, "Skip the per-part alignment");
  AddCommonOptions(app, &common);
  return RunApp(app, args, [&] {
    ApplyCommonOptions(common);
    ThreadScope threads(common.threads);
    const Manifest m = LoadManifest(manifest_path);
    if (db_path.empty()) db_path = AlignDatabasePath(m);
    if (!fs::exists(db_path))
      throw InputError(Str(db_path, ": no shape-view database; run `viewaug build-db ", manifest_path, "` first"));
    const ShapeViewDatabase db = LoadShapeViewDatabase(db_path);
    ShapeLibrary library(&db);
    EnsureGeneratedDatasets(m, common.quiet);  // a "generated" dataset is made on first use, as augment does
    const std::string envmap = AlignEnvmap(m);
    std::vector<SetRef> sets = m.augment_sets;
    if (!set_name.empty()) sets = {m.ParseSetRef(set_name)};
    AlignStages stages;
    stages.fine = !no_fine;
    stages.part = !no_fine && !no_part;

    struct Item {
      const VocDataset* ds;
      int image;
      int object;
    };
    std::vector<std::unique_ptr<VocDataset>> datasets;
    std::vector<Item> items;
    for (const auto& ref : sets) {
      const DatasetSpec& spec = m.Dataset(ref.dataset);
      datasets.push_back(std::make_unique<VocDataset>(LoadDataset(spec, ref.set, DatasetLoadOptionsFor(m))));
      const VocDataset& ds = *datasets.back();
      int count = 0;
      for (int i = 0; i < static_cast<int>(ds.images.size()); ++i) {
        for (int k = 0; k < static_cast<int>(ds.images[i].objects.size()); ++k) {
          const auto& o = ds.images[i].objects[k];
          bool known = false;
          for (const auto& s : db.shapes) known |= s.class_name == o.name;
          if (!known || (limit > 0 && count >= limit)) continue;
          const int min_box_px = m.AlignmentFor(o.name).min_box_px;
          if (o.box.Width() < min_box_px || o.box.Height() < min_box_px) continue;
          items.push_back({&ds, i, k});
          ++count;
        }
      }
    }
    const fs::path dir(out);
    fs::create_directories(dir);
    std::mutex mutex;
    std::vector<std::string> failures;
    int done = 0;
    ParallelFor(0, static_cast<int64_t>(items.size()), [&](int64_t n) {
      const Item& it = items[n];
      const ImageRecord& rec = it.ds->images[it.image];
      const std::string stem = Str(rec.id, "_", it.object);
      try {
        AlignQuery q;
        q.photo = ReadImage(it.ds->ImagePath(rec));
        q.box = rec.objects[it.object].box;
        q.image_id = rec.id;
        q.object_index = it.object;
        q.class_name = rec.objects[it.object].name;
        const AlignmentOptions options = m.AlignmentFor(q.class_name);
        if (options.mask == QueryMaskMethod::kAnnotation) {
          const cv::Mat idx = ReadIndexMask(it.ds->SegmentationPath(rec.id));
          q.mask = idx == (it.object + 1);
        }
        AlignCostOptions cost = ClassCostOptions(ClassSpec(), options);
        for (const ClassSpec& c : m.classes)
          if (c.name == q.class_name) cost = ClassCostOptions(c, options);
        const Alignment a = AlignObject(db, library, q, options, m.seed, stages, envmap, cost);
        const auto& fin = a.stages.back();
        const AlignedRender r = RenderAlignment(*library.Get(fin.shape), a.camera, a.scale, a.parts, q.photo);
        WriteAlignmentJson((dir / (stem + ".json")).string(), a);
        WriteImage(dir / (stem + "_overlay.png"), r.overlay);
        WriteImage(dir / (stem + "_mask.png"), r.mask * 255);
        std::lock_guard<std::mutex> lock(mutex);
        ++done;
        if (!common.quiet)
          std::cout << stem << ": " << a.shape_spec << " azimuth " << a.view.azimuth << " elevation "
                    << a.view.elevation << "\n";
      } catch (const InputError& e) {
        std::lock_guard<std::mutex> lock(mutex);
        failures.push_back(Str(stem, ": ", e.what()));
      }
    });
    for (const auto& f : failures) std::cerr << "viewaug align: error: " << f << "\n";
    if (!common.quiet) std::cout << "aligned " << done << " of " << items.size() << " objects into " << out << "\n";
    return failures.empty() ? 0 : 1;
  });
}

}  // namespace viewaug::cli
