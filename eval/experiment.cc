#include "eval/experiment.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "augment/pipeline/augment.h"
#include "augment/pipeline/benchmark_gen.h"
#include "augment/pipeline/contact_sheet.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "datasets_manifest/dataset_info.h"
#include "datasets_manifest/dataset_loader.h"
#include "datasets_manifest/voc.h"
#include "detectors/dpm/model.h"
#include "detectors/dpm/score.h"
#include "detectors/dpm/train.h"
#include "eval/ap.h"
#include "eval/comp3.h"
#include "eval/pilot.h"
#include "eval/pr_plot.h"

namespace viewaug {

using nlohmann::json;

namespace {

struct SetSource {
  fs::path root;
  std::string set;
};

std::string Slug(const std::string& s) {
  std::string o;
  for (char c : s) o += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return o;
}

std::string Fmt(double ap) {
  if (!std::isfinite(ap)) return "n/a";
  char b[16];
  std::snprintf(b, sizeof b, "%.1f", 100.0 * ap);
  return b;
}

void EnsureDatasets(const Manifest& m) {
  for (const auto& d : m.datasets) {
    if (d.format != "generated") continue;
    GenerateOptions g;
    g.seed = m.seed;
    GenerateBenchmark(*d.generate, d.root, g);
  }
}

// The training images of one row: the real images of its sets (from the source datasets) and,
// when the row adds synthesized views, the synthetic images made from its synth sources (from
// the augmented dataset; the "<set>+synth" lists there hold both, the "synth" list tells them apart).
struct RowImage {
  fs::path path;
  ImageRecord record;
  bool synthetic = false;
};
std::vector<RowImage> CollectRowImages(const Manifest& m, const fs::path& augmented, const ExperimentRow& row) {
  std::vector<RowImage> out;
  std::set<std::string> seen;
  for (const auto& t : row.train) {
    const SetRef ref = m.ParseSetRef(t);
    const VocDataset ds = LoadDataset(m.Dataset(ref.dataset), ref.set, DatasetLoadOptionsFor(m));
    for (const auto& r : ds.images)
      if (seen.insert(r.id).second) out.push_back({ds.ImagePath(r), r, false});
  }
  if (!row.synth) return out;
  std::set<std::string> synthetic;
  for (const auto& r : LoadVocDataset(augmented, m.output.synth_set).images) synthetic.insert(r.id);
  for (const auto& t : row.SynthSources()) {
    const SetRef ref = m.ParseSetRef(t);
    const VocDataset ds = LoadVocDataset(augmented, ref.set + "+" + m.output.synth_set);
    for (const auto& r : ds.images)
      if (synthetic.count(r.id) && seen.insert(r.id).second) out.push_back({ds.ImagePath(r), r, true});
  }
  return out;
}

// report.html's gallery: for the first `sources` source images of `row`'s synth sources that
// have synthesized views, the source photo followed by up to `views_per_source` of its views
// (grouped through each view's provenance/<id>.json "source_image"), one source per sheet row.
// Returns an empty Mat when the row has no synthesized views.
cv::Mat SourceViewGallery(const Manifest& m, const fs::path& augmented, const ExperimentRow& row, int sources = 6,
                          int views_per_source = 5) {
  std::vector<ImageRecord> records;
  std::vector<fs::path> paths;
  std::set<std::string> synthetic;
  for (const auto& r : LoadVocDataset(augmented, m.output.synth_set).images) synthetic.insert(r.id);
  // (source record, its path, its views with their paths), in source-set order.
  struct Group {
    ImageRecord source;
    fs::path path;
    std::vector<std::pair<ImageRecord, fs::path>> views;
  };
  std::vector<Group> groups;
  for (const auto& t : row.SynthSources()) {
    const SetRef ref = m.ParseSetRef(t);
    const VocDataset src = LoadDataset(m.Dataset(ref.dataset), ref.set, DatasetLoadOptionsFor(m));
    const VocDataset aug = LoadVocDataset(augmented, ref.set + "+" + m.output.synth_set);
    std::map<std::string, std::vector<std::pair<ImageRecord, fs::path>>> views;  // source image id -> views
    for (const auto& r : aug.images) {
      if (!synthetic.count(r.id)) continue;
      const fs::path prov = augmented / "provenance" / (r.id + ".json");
      if (!fs::exists(prov)) continue;
      const json p = json::parse(ReadFile(prov));
      if (p.value("dataset", ref.dataset) != ref.dataset) continue;
      views[p.value("source_image", std::string())].emplace_back(r, aug.ImagePath(r));
    }
    for (const auto& r : src.images)
      if (auto it = views.find(r.id); it != views.end()) groups.push_back({r, src.ImagePath(r), it->second});
  }
  // Sheet rows must be full: show as many views per source as the best-covered source has (at
  // most views_per_source), and only sources with that many.
  size_t k = 0;
  for (const auto& g : groups) k = std::max(k, std::min<size_t>(g.views.size(), views_per_source));
  int shown = 0;
  for (const auto& g : groups) {
    if (k == 0 || shown >= sources || g.views.size() < k) continue;
    records.push_back(g.source);
    paths.push_back(g.path);
    for (size_t i = 0; i < k; ++i) {
      records.push_back(g.views[i].first);
      paths.push_back(g.views[i].second);
    }
    ++shown;
  }
  if (records.empty()) return {};
  ContactSheetOptions o;
  o.columns = static_cast<int>(k) + 1;
  return MakeContactSheet(records, paths, o);
}

}  // namespace

std::string ResultsMarkdown(const std::vector<ExperimentResultRow>& rows) {
  // One table per (test set, metric): rows = training rows, columns = N.
  std::vector<std::string> tests, metrics, trains;
  std::vector<int> comps;
  auto add = [](auto& v, const auto& x) {
    if (std::find(v.begin(), v.end(), x) == v.end()) v.push_back(x);
  };
  std::map<std::tuple<std::string, std::string, std::string, int>, const ExperimentResultRow*> at;
  for (const auto& r : rows) {
    add(tests, r.test);
    add(metrics, r.metric);
    add(trains, r.train);
    add(comps, r.components);
    at[{r.test, r.metric, r.train, r.components}] = &r;
  }
  std::string md = "# viewaug experiment: detection AP (%)\n\n";
  for (const auto& metric : metrics)
    for (const auto& test : tests) {
      md += Str("## ", test, " (", metric == "voc07" ? "VOC2007 11-point AP" : "VOC2010 area AP", ")\n\n");
      md += "| Training | #views real/synth |";
      for (int n : comps) md += Str(" N=", n, " |");
      md += "\n|---|---|";
      for (size_t i = 0; i < comps.size(); ++i) md += "---|";
      md += "\n";
      for (const auto& train : trains) {
        const ExperimentResultRow* any = nullptr;
        std::string cells;
        for (int n : comps) {
          auto it = at.find({test, metric, train, n});
          if (it != at.end()) any = it->second;
          cells += Str(" ", it == at.end() ? "-" : Fmt(it->second->ap), " |");
        }
        md += Str("| ", train, " | ", any ? Str(any->real, "/", any->synth) : "-", " |", cells, "\n");
      }
      md += "\n";
    }
  return md;
}

std::vector<ExperimentResultRow> RunExperiment(const Manifest& m, const fs::path& out,
                                               const ExperimentRunOptions& o) {
  fs::create_directories(out);
  EnsureDatasets(m);
  bool any_synth = false;
  for (const auto& r : m.experiment.rows) any_synth |= r.synth;
  fs::path augmented;
  if (any_synth) {
    Manifest am = m;
    am.output.dir = (out / "augment").string();
    LogInfo("experiment: augmenting (", am.synthesis.method, ", ", am.views.count, " views per object, alignment ",
            am.alignment.source, ")");
    AugmentRunOptions ao;
    ao.quiet = o.quiet;
    RunAugmentation(am, ao);
    augmented = am.OutputDir();
  }
  if (m.classes.empty()) throw InputError("experiment: no classes");
  const std::string cls = m.classes[0].name;

  // Negatives for training.
  std::vector<DpmTrainImage> negatives;
  for (const auto& ref : m.negative_sets) {
    const VocDataset ds = LoadDataset(m.Dataset(ref.dataset), ref.set, DatasetLoadOptionsFor(m));
    for (const auto& r : ds.images) {
      bool has = false;
      for (const auto& ob : r.objects) has |= ob.name == cls;
      if (!has) negatives.push_back({r.id, ds.ImagePath(r), {}});
    }
  }
  if (negatives.empty()) throw InputError(Str(m.file.string(), ": experiment needs sets.negatives with images without '", cls, "'"));

  // Test sets and the union of their images (detected once per model).
  std::vector<VocDataset> tests;
  std::map<std::string, std::pair<fs::path, ImageRecord>> test_images;
  for (const auto& t : m.evaluation.test_sets) {
    const SetRef ref = m.ParseSetRef(t);
    tests.push_back(LoadDataset(m.Dataset(ref.dataset), ref.set, DatasetLoadOptionsFor(m)));
    for (const auto& r : tests.back().images) test_images.emplace(r.id, std::make_pair(tests.back().ImagePath(r), r));
  }

  std::vector<ExperimentResultRow> results;
  std::map<std::string, std::vector<eval::PrCurve>> curves;  // per test set (voc07)
  DetectorOptions det = m.detector;
  // experiment.pilot: the rows of Table 1 (eval/pilot.h), trained on the pilot sets (all synthetic).
  std::vector<ExperimentRow> train_rows = m.experiment.rows;
  std::map<std::string, PilotSet> pilot_sets;
  if (m.experiment.pilot) {
    PilotOptions po;
    po.quiet = o.quiet;
    for (auto& p : BuildPilotSets(m, out, augmented, po)) {
      for (const auto& r : train_rows)
        if (r.name == p.name) throw InputError(Str(m.file.string(), ": experiment row \"", p.name, "\" is a pilot row's name"));
      train_rows.push_back({p.name, {}, false, {}});
      pilot_sets[p.name] = p;
    }
  }
  for (const auto& row : train_rows) {
    // Positives: the real images of the row's sets plus, for "+synth" rows, the synthesized views of its sources.
    std::vector<DpmTrainImage> positives;
    int real = 0, synth = 0;
    for (const auto& ri : CollectRowImages(m, augmented, row)) {
      DpmTrainImage im{ri.record.id, ri.path, {}};
      for (const auto& ob : ri.record.objects)
        if (ob.name == cls && !ob.difficult) im.boxes.push_back(ob.box);
      if (im.boxes.empty()) continue;
      (ri.synthetic ? synth : real)++;
      positives.push_back(std::move(im));
    }
    if (auto it = pilot_sets.find(row.name); it != pilot_sets.end()) {
      const VocDataset ds = LoadVocDataset(it->second.root, it->second.set);
      for (const auto& r : ds.images) {
        DpmTrainImage im{r.id, ds.ImagePath(r), {}};
        for (const auto& ob : r.objects)
          if (ob.name == cls && !ob.difficult) im.boxes.push_back(ob.box);
        if (im.boxes.empty()) continue;
        ++synth;
        positives.push_back(std::move(im));
      }
    }
    for (int n : m.experiment.components) {
      const std::string tag = Str(Slug(row.name), "_N", n);
      const fs::path model_file = out / "models" / (tag + ".dpm");
      DpmModel model;
      std::error_code ec;
      if (fs::exists(model_file, ec)) {
        model = ReadDpmModel(model_file.string());
      } else {
        det.components = n;
        DpmTrainOptions to = DpmTrainOptions::FromDetectorOptions(det);
        to.quiet = o.quiet;
        LogInfo("experiment: training ", row.name, " N=", n, " on ", positives.size(), " positive images (", real,
                " real, ", synth, " synthetic), ", negatives.size(), " negatives");
        model = TrainDpm(positives, negatives, to, cls);
        fs::create_directories(model_file.parent_path());
        WriteDpmModel(model_file.string(), model);
      }
      const fs::path dets_file = out / "detections" / (tag + ".txt");
      std::vector<eval::Detection> dets;
      if (fs::exists(dets_file, ec)) {
        dets = eval::ReadComp3(dets_file);
      } else {
        std::vector<std::pair<fs::path, std::string>> list;
        for (const auto& [id, pr] : test_images) list.push_back({pr.first, id});
        std::vector<std::vector<eval::Detection>> per(list.size());
        Progress progress(Str("detect ", row.name, " N=", n), static_cast<int64_t>(list.size()), o.quiet);
        ParallelFor(0, static_cast<int64_t>(list.size()), [&](int64_t i) {
          const cv::Mat img = ReadImage(list[i].first);
          for (const auto& p : DetectDpm(model, img, model.threshold, m.detector.nms_overlap))
            per[i].push_back({list[i].second, p.score, p.box});
          progress.Add();
        });
        progress.Finish();
        for (auto& v : per) dets.insert(dets.end(), v.begin(), v.end());
        fs::create_directories(dets_file.parent_path());
        eval::WriteComp3(dets_file, dets);
      }
      for (size_t t = 0; t < tests.size(); ++t) {
        const auto gt = eval::GroundTruthForClass(tests[t].images, cls);
        for (const auto& metric_name : m.evaluation.metrics) {
          eval::ApOptions ao;
          eval::ParseApMetric(metric_name, &ao.metric);
          ao.min_overlap = m.evaluation.min_overlap;
          const eval::ApResult r = eval::EvaluateDetections(gt, dets, ao);
          results.push_back({row.name, n, m.evaluation.test_sets[t], metric_name, r.ap, real, synth});
          if (metric_name == "voc07")
            curves[m.evaluation.test_sets[t]].push_back(eval::CurveFromResult(r, Str(row.name, " N=", n)));
          LogInfo("experiment: ", row.name, " N=", n, " ", m.evaluation.test_sets[t], " ", metric_name, " AP ",
                  Fmt(r.ap));
        }
      }
    }
  }

  // results.json, results.md
  json rows = json::array();
  for (const auto& r : results)
    rows.push_back({{"train", r.train}, {"components", r.components}, {"test", r.test}, {"metric", r.metric},
                    {"ap", std::isfinite(r.ap) ? json(r.ap) : json(nullptr)}, {"real", r.real}, {"synth", r.synth}});
  WriteFileAtomic(out / "results.json", json{{"rows", rows}}.dump(2) + "\n");
  std::string md = ResultsMarkdown(results);
  if (m.experiment.pilot) md += PilotMarkdown(results, m.experiment.rows[0].name);
  WriteFileAtomic(out / "results.md", md);

  // report.html: tables, PR curves per test set, training viewpoint histograms, gallery.
  std::string html = "<!doctype html><html><head><meta charset=\"utf-8\"><title>viewaug experiment</title>"
                     "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}table{border-collapse:collapse}"
                     "td,th{border:1px solid #999;padding:4px 8px;text-align:right}img{max-width:100%}</style></head><body>"
                     "<h1>viewaug experiment</h1>";
  html += Str("<p>Manifest: ", m.file.string(), ". Synthesis: ", m.synthesis.method, ", ", m.views.count,
              " views per object, alignment: ", m.alignment.source, ".</p>");
  // Tables (from the markdown structure, rendered as HTML).
  {
    std::vector<std::string> tests_seen, metrics_seen, trains_seen;
    std::vector<int> comps;
    for (const auto& r : results) {
      if (std::find(tests_seen.begin(), tests_seen.end(), r.test) == tests_seen.end()) tests_seen.push_back(r.test);
      if (std::find(metrics_seen.begin(), metrics_seen.end(), r.metric) == metrics_seen.end()) metrics_seen.push_back(r.metric);
      if (std::find(trains_seen.begin(), trains_seen.end(), r.train) == trains_seen.end()) trains_seen.push_back(r.train);
      if (std::find(comps.begin(), comps.end(), r.components) == comps.end()) comps.push_back(r.components);
    }
    for (const auto& metric : metrics_seen)
      for (const auto& test : tests_seen) {
        html += Str("<h2>", test, " &mdash; ", metric, " AP (%)</h2><table class=\"results\"><tr><th>Training</th><th>#views real/synth</th>");
        for (int n : comps) html += Str("<th>N=", n, "</th>");
        html += "</tr>";
        for (const auto& train : trains_seen) {
          std::string cells, counts = "-";
          for (int n : comps) {
            std::string cell = "-";
            for (const auto& r : results)
              if (r.test == test && r.metric == metric && r.train == train && r.components == n) {
                cell = Fmt(r.ap);
                counts = Str(r.real, "/", r.synth);
              }
            cells += Str("<td>", cell, "</td>");
          }
          html += Str("<tr><th>", train, "</th><td>", counts, "</td>", cells, "</tr>");
        }
        html += "</table>";
      }
  }
  html += "<h2>Precision-recall (VOC2007)</h2>";
  for (const auto& [test, cs] : curves) {
    eval::PrPlotOptions po;
    po.title = test;
    const std::string png = Str("pr_", Slug(test), ".png");
    eval::WritePrPlot(out / png, cs, po);
    html += Str("<figure><img src=\"", png, "\" alt=\"PR curves on ", test, "\"><figcaption>", test, "</figcaption></figure>");
  }
  html += "<h2>Viewpoints of the training sets</h2>";
  for (const auto& row : m.experiment.rows) {
    std::vector<ImageRecord> recs;
    for (auto& ri : CollectRowImages(m, augmented, row)) recs.push_back(std::move(ri.record));
    DatasetInfo info = ComputeDatasetInfo(recs);
    info.set = row.name;
    const std::string png = Str("viewpoints_", Slug(row.name), ".png");
    WriteImage(out / png, PlotViewpointHistogram(info));
    html += Str("<figure><img src=\"", png, "\" alt=\"viewpoints of ", row.name, "\"><figcaption>", row.name,
                "</figcaption></figure>");
  }
  if (!augmented.empty()) {
    for (const auto& row : m.experiment.rows) {
      if (!row.synth) continue;
      const cv::Mat gallery = SourceViewGallery(m, augmented, row);
      if (gallery.empty()) break;
      WriteImage(out / "gallery.png", gallery);
      html += Str("<h2>Source photos and their synthesized views (", row.name,
                  ")</h2><p>Each row: a training photo of ", row.name,
                  "'s synth sources (first column) and synthesized views made from it; labels are azimuth/elevation.</p>"
                  "<img src=\"gallery.png\" alt=\"source photos beside their synthesized views\">");
      break;
    }
  }
  html += "</body></html>\n";
  WriteFileAtomic(out / "report.html", html);
  return results;
}

}  // namespace viewaug
