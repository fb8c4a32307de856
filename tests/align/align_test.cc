#include "augment/align/align.h"

#include <filesystem>
#include <functional>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "augment/align/anneal.h"
#include "augment/align/cues.h"
#include "augment/align/metrics.h"
#include "augment/align/render_cost.h"
#include "augment/mesh/import.h"
#include "augment/render/gbuffer.h"
#include "augment/render/preview.h"
#include "core/error.h"
#include "core/io.h"
#include "core/rng.h"
#include "tests/render/test_meshes.h"

namespace viewaug {
namespace {

TEST(Anneal, FindsTheMinimumOfAToyQuadratic) {
  // 10-D bowl with its minimum away from the start and different curvatures per axis.
  const std::vector<double> target = {0.5, -0.3, 0.8, 0.1, -0.7, 0.2, 0.6, -0.5, 0.3, -0.1};
  auto cost = [&](const std::vector<double>& x) {
    double c = 0;
    for (size_t i = 0; i < x.size(); ++i) c += (1 + i) * (x[i] - target[i]) * (x[i] - target[i]);
    return c;
  };
  AnnealOptions o;
  o.iterations = 3000;
  Rng rng(1);
  const AnnealResult r = Anneal(std::vector<double>(10, 0.0), std::vector<double>(10, 0.2),
                                std::vector<double>(10, -1.0), std::vector<double>(10, 1.0), cost, o, &rng);
  EXPECT_EQ(r.evaluations, 3001);
  EXPECT_LT(r.best_cost, 0.01 * r.initial_cost);
  for (int i = 0; i < 10; ++i) EXPECT_NEAR(r.best[i], target[i], 0.1) << i;
  // Deterministic given the seed.
  Rng rng2(1);
  const AnnealResult r2 = Anneal(std::vector<double>(10, 0.0), std::vector<double>(10, 0.2),
                                 std::vector<double>(10, -1.0), std::vector<double>(10, 1.0), cost, o, &rng2);
  EXPECT_EQ(r.best, r2.best);
}

TEST(Anneal, RespectsBoundsAndEscapesALocalMinimum) {
  // f(x) = x^2 - 0.6 cos(8 x): local minima every ~0.8; the start sits in one at x ~ 0.77.
  auto cost = [](const std::vector<double>& x) { return x[0] * x[0] - 0.6 * std::cos(8 * x[0]) + 1; };
  AnnealOptions o;
  o.iterations = 600;
  o.temperature_fraction = 0.5;
  Rng rng(3);
  const AnnealResult r = Anneal({0.77}, {0.4}, {-0.9}, {2.0}, cost, o, &rng);
  EXPECT_NEAR(r.best[0], 0.0, 0.05);
  EXPECT_GE(r.best[0], -0.9);
}

TEST(Anneal, AKnownStartCostSavesOneEvaluationAndChangesNothingElse) {
  auto cost = [](const std::vector<double>& x) { return (x[0] - 0.3) * (x[0] - 0.3) + (x[1] + 0.2) * (x[1] + 0.2); };
  AnnealOptions o;
  o.iterations = 50;
  Rng a(5), b(5);
  const AnnealResult r1 = Anneal({0.1, 0.1}, {0.1, 0.1}, {-1, -1}, {1, 1}, cost, o, &a);
  const AnnealResult r2 = Anneal({0.1, 0.1}, {0.1, 0.1}, {-1, -1}, {1, 1}, cost, o, &b, cost({0.1, 0.1}));
  EXPECT_EQ(r1.evaluations, 51);
  EXPECT_EQ(r2.evaluations, 50);
  EXPECT_EQ(r1.best, r2.best);
  EXPECT_EQ(r1.best_cost, r2.best_cost);
  EXPECT_EQ(r1.initial_cost, r2.initial_cost);
}

// A unit square in the plane y = 0 facing -Y (the viewbench front), seen from azimuth 0.
struct SquareScene {
  Mesh mesh;
  Camera camera;
  cv::Mat photo;
  SquareScene() {
    testing::AddQuad(&mesh, {-0.5f, 0, 0}, {0.5f, 0, 0}, {0.5f, 0, 1}, {-0.5f, 0, 1});
    mesh.source = "square";
    camera = CameraFromView({0.0, 0.0, 4.0, 100.0, 0.0, 0.0, 0.0}, {0, 0, 0.5}, 320, 240);
    // A photo with structure everywhere, so that misplaced texturing changes colours.
    photo = cv::Mat(240, 320, CV_8UC3);
    for (int y = 0; y < 240; ++y)
      for (int x = 0; x < 320; ++x)
        photo.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>(x * 7 % 256), static_cast<uint8_t>(y * 5 % 256),
                                              static_cast<uint8_t>((x + y) * 3 % 256));
  }
  PlacedShape Placed(const Camera& c) const {
    PlacedShape p;
    p.mesh = &mesh;
    p.camera = c;
    return p;
  }
};

TEST(AlignmentMetrics, IdenticalAlignmentsScoreOne) {
  const SquareScene s;
  const AlignmentScores r = CompareAlignments(s.Placed(s.camera), s.Placed(s.camera), s.photo);
  EXPECT_DOUBLE_EQ(r.iou, 1.0);
  EXPECT_NEAR(r.normal_iou, 1.0, 1e-6);
  EXPECT_DOUBLE_EQ(r.novel_view, 1.0);
}

TEST(AlignmentMetrics, ShiftedSquareMatchesTheAnalyticOverlap) {
  const SquareScene s;
  // The square spans fx / 4 = 222.2 px; shifting the camera by 0.1 object units along its x moves
  // the image by fx * 0.1 / 4 = 22.2 px, so IoU = (222.2 - 22.2) / (222.2 + 22.2) = 0.818.
  Camera shifted = s.camera;
  shifted.t.x() += 0.1;
  const double w = s.camera.fx / 4.0, d = s.camera.fx * 0.1 / 4.0;
  const AlignmentScores r = CompareAlignments(s.Placed(s.camera), s.Placed(shifted), s.photo);
  EXPECT_NEAR(r.iou, (w - d) / (w + d), 0.01);
  EXPECT_NEAR(r.normal_iou, r.iou, 1e-6);  // same screen-space normals
  EXPECT_LT(r.novel_view, 0.95);           // the photo's pattern lands elsewhere
  EXPECT_GT(r.novel_view, 0.0);
  // IoU agrees with the silhouettes' IoU computed independently.
  const cv::Mat ma = RenderAlignment(s.mesh, s.camera, Eigen::Vector3d::Ones(), {}, cv::Mat()).mask;
  const cv::Mat mb = RenderAlignment(s.mesh, shifted, Eigen::Vector3d::Ones(), {}, cv::Mat()).mask;
  EXPECT_DOUBLE_EQ(r.iou, MaskIoU(ma, mb));
}

TEST(AlignmentMetrics, TurnedSquareWeighsOverlapByTheNormalsCosine) {
  const SquareScene s;
  // The found alignment sees the square from azimuth 40: its screen-space normal is turned by
  // 40 degrees against the truth's, so every agreeing pixel counts cos 40.
  const Camera turned = CameraFromView({40.0, 0.0, 4.0, 100.0, 0.0, 0.0, 0.0}, {0, 0, 0.5}, 320, 240);
  const AlignmentScores r = CompareAlignments(s.Placed(s.camera), s.Placed(turned), s.photo);
  EXPECT_GT(r.iou, 0.5);
  EXPECT_LT(r.iou, 0.9);
  EXPECT_NEAR(r.normal_iou, std::cos(DegToRad(40.0)) * r.iou, 1e-4);
}

TEST(Pruning, IndexMatchesBruteForce) {
  ShapeViewDatabase db;
  db.shapes = {{"car", "a", 8}, {"car", "b", 8}};
  Rng rng(9);
  for (int i = 0; i < 800; ++i) {
    ShapeViewSample s;
    s.shape = static_cast<int>(rng.UniformInt(2));
    s.index = i;
    s.grid = {2 + static_cast<int>(rng.UniformInt(20)), 2 + static_cast<int>(rng.UniformInt(28))};
    db.samples.push_back(s);
  }
  db.SortSamples();
  for (int q = 0; q < 200; ++q) {
    const HogGrid g{1 + static_cast<int>(rng.UniformInt(24)), 1 + static_cast<int>(rng.UniformInt(32))};
    for (double p : {0.0, 1.0, 2.0, 1.5}) {
      EXPECT_EQ(db.Prune(g, p), db.PruneBruteForce(g, p)) << g.rows << "x" << g.cols << " p " << p;
    }
  }
  EXPECT_FALSE(db.Prune({10, 10}, 1).empty());
}

// FineStarts against a brute-force reading of its contract: best first, then greedily the
// best remaining sample that is not the same shape within the azimuth of one taken.
TEST(FineStarts, MatchesTheGreedyRuleByBruteForce) {
  ShapeViewDatabase db;
  db.shapes = {{"chair", "a", 8}, {"chair", "b", 8}, {"chair", "c", 8}};
  Rng rng(5);
  std::vector<std::pair<double, int>> scored;
  for (int i = 0; i < 300; ++i) {
    ShapeViewSample s;
    s.shape = static_cast<int>(rng.UniformInt(3));
    s.view.azimuth = rng.Uniform(0.0, 360.0);
    db.samples.push_back(s);
    // Coarse scores with ties (rounded), so the index order of ties matters.
    scored.emplace_back(std::round(rng.Uniform(0.0, 20.0)), i);
  }
  for (int count : {1, 2, 3, 5, 12})
    for (double az : {0.0, 30.0, 45.0, 180.0}) {
      const std::vector<int> got = FineStarts(db, scored, count, az);
      // Brute force: repeatedly the highest score (lowest index on ties) among the allowed.
      std::vector<int> want;
      std::vector<bool> used(db.samples.size(), false);
      while (static_cast<int>(want.size()) < count) {
        int pick = -1;
        for (const auto& [sc, i] : scored) {
          bool near = false;
          for (int j : want)
            near |= db.samples[j].shape == db.samples[i].shape &&
                    AzimuthErrorDeg(db.samples[j].view.azimuth, db.samples[i].view.azimuth) < az;
          if (used[i] || near) continue;
          if (pick < 0 || sc > scored[pick].first || (sc == scored[pick].first && i < pick)) pick = i;
        }
        if (pick < 0) break;
        used[pick] = true;
        want.push_back(pick);
      }
      EXPECT_EQ(got, want) << "count " << count << " azimuth " << az;
      // az 180 with 3 shapes: one start per shape at most.
      if (az == 180.0) {
        EXPECT_LE(got.size(), 3u);
      }
    }
}

TEST(Features, GridFollowsAspectAndCellCount) {
  const HogGrid g = ChooseGrid(300, 100, 150, 30);
  EXPECT_EQ(g.cols, 21);
  EXPECT_EQ(g.rows, 7);
  const HogGrid t = ChooseGrid(50, 400, 150, 30);
  EXPECT_EQ(t.cols, 4);
  EXPECT_EQ(t.rows, 30);  // clamped
}

constexpr const char* kForestEnvmap = "/usr/share/blender/datafiles/studiolights/world/forest.exr";  // blender-data

// Everything the recovery test needs, built once (small: one shape, few samples, ~60 cells).
struct SmallSetup {
  AlignmentOptions align;
  ShapeViewDatabase db;
  std::string envmap;
};

const SmallSetup& SharedSetup() {
  static SmallSetup* s = [] {
    auto* out = new SmallSetup;
    const auto photos = DefaultLdaPhotos();
    LdaLearnOptions lo;
    lo.max_offset = 14;
    lo.scales = {0.5, 0.35};
    lo.mask_images = 60;
    lo.mask_size = 320;
    const LdaWhitener img(LearnImageStats(photos, lo), 0.01);
    const LdaWhitener msk(LearnMaskStats(lo), 0.01);
    out->align.samples_per_shape = 96;
    out->align.hog_cells = 60;
    out->align.focal_mm = {35.0, 85.0};
    out->align.fine_iterations = 200;
    out->align.part_passes = 6;
    out->align.part_iterations = 10;
    out->align.render_size = 120;
    DatabaseBuildOptions bo;
    bo.render_size = 160;
    bo.max_side = 14;
    bo.ao_samples = 2;
    out->envmap = kForestEnvmap;  // HaveData() requires it: no silent fallback to no envmap
    bo.envmap = out->envmap;
    out->db = BuildShapeViewDatabase({{"car", "sh3d:Scopia/peugeot-308", 4}}, out->align, bo, img, msk, 7);
    return out;
  }();
  return *s;
}

bool HaveData() {
  return std::filesystem::exists("/usr/share/sweethome3d/furniture/Scopia.sh3f") &&
         std::filesystem::exists(kForestEnvmap) && DefaultLdaPhotos().size() >= 5;
}

TEST(ShapeViewDatabase, SamplesCoverTheRequestedElevationsAndRoundTrip) {
  if (!HaveData()) GTEST_SKIP() << "needs sweethome3d-furniture, blender-data and opencv-doc (scripts/setup.sh)";
  const SmallSetup& s = SharedSetup();
  ASSERT_EQ(s.db.samples.size(), 96u);
  int below = 0;
  for (const auto& smp : s.db.samples) {
    // The look-at point is off-centre, so the elevation about the box centre can leave the band a bit.
    EXPECT_GT(smp.view.elevation, -25);
    EXPECT_LT(smp.view.elevation, 75);
    below += smp.view.elevation < 0;
    EXPECT_EQ(smp.lum.w.size(), static_cast<size_t>(smp.grid.rows * smp.grid.cols * kFhogChannels));
    EXPECT_GT(smp.box.w, 40);  // the shape fills the view
  }
  EXPECT_LT(below, 30);
  const auto path = std::filesystem::temp_directory_path() / "viewaug_svdb_test.db";
  SaveShapeViewDatabase(path.string(), s.db);
  const ShapeViewDatabase back = LoadShapeViewDatabase(path.string());
  ASSERT_EQ(back.samples.size(), s.db.samples.size());
  EXPECT_EQ(back.samples[17].lum.w, s.db.samples[17].lum.w);
  EXPECT_EQ(back.samples[17].camera.R, s.db.samples[17].camera.R);
  EXPECT_EQ(back.shapes[0].spec, "sh3d:Scopia/peugeot-308");
  std::filesystem::remove(path);
}

TEST(AlignObject, RecoversAKnownPoseOverAPhoto) {
  if (!HaveData()) GTEST_SKIP() << "needs sweethome3d-furniture, blender-data and opencv-doc (scripts/setup.sh)";
  const SmallSetup& s = SharedSetup();
  // The query: the database shape at a known pose, photo-mode render over a real photo.
  Mesh mesh = LoadMesh("sh3d:Scopia/peugeot-308");
  RenderScene scene(mesh);
  const ViewParams truth{40.0, 18.0, 2.6, 50.0, 0.0, 0.0, 0.0};
  const Eigen::Vector3d centre = scene.WorldBounds().Center().cast<double>();
  const Camera cam = CameraFromView(truth, centre, 400, 300);
  RenderOptions ro;
  ro.photo = true;
  ro.envmap = s.envmap;
  ro.ao_samples = 4;
  const GBuffer g = Render(scene, cam, ro);
  cv::Mat bg = ReadImage(DefaultLdaPhotos()[1]);  // fruits
  cv::resize(bg, bg, cv::Size(400, 300));
  const cv::Mat photo = CompositeOverPhoto(g, bg, 1.0);
  const PixelBox pb = MaskBox(g.mask);
  AlignQuery q;
  q.photo = photo;
  q.box = {pb.x0 + 1, pb.y0 + 1, pb.x0 + pb.w, pb.y0 + pb.h};
  q.image_id = "synthetic";
  q.class_name = "car";
  ShapeLibrary lib(&s.db);
  AlignStages st;
  st.baselines = true;
  const Alignment a = AlignObject(s.db, lib, q, s.align, 1, st, s.envmap);
  ASSERT_NE(a.Stage("coarse"), nullptr);
  ASSERT_NE(a.Stage("fine"), nullptr);
  ASSERT_NE(a.Stage("part"), nullptr);
  const auto iou = [&](const StageResult& r) {
    return MaskIoU(RenderAlignment(*lib.Get(r.shape), r.camera, r.scale, r.parts, cv::Mat()).mask, g.mask);
  };
  const double iou_coarse = iou(*a.Stage("coarse")), iou_fine = iou(*a.Stage("fine"));
  const double iou_part = iou(*a.Stage("part"));
  std::printf("IoU coarse %.3f fine %.3f part %.3f; azimuth %.1f (truth %.1f) elevation %.1f\n",
              iou_coarse, iou_fine, iou_part, a.view.azimuth, truth.azimuth, a.view.elevation);
  EXPECT_LT(AzimuthErrorDeg(a.view.azimuth, truth.azimuth), 10.0);
  EXPECT_LT(std::abs(a.view.elevation - truth.elevation), 10.0);
  EXPECT_GE(iou_fine, 0.9);
  EXPECT_GE(iou_part, 0.9);
  EXPECT_GE(iou_fine, iou_coarse - 0.02);
  // Annealing never ends worse than it started.
  EXPECT_LE(a.Stage("fine")->score, a.Stage("fine")->start_score);
  EXPECT_LE(a.Stage("part")->score, a.Stage("fine")->score);
  EXPECT_DOUBLE_EQ(a.Stage("part")->start_score, a.Stage("fine")->score);
  // The part stage scores its moves on incremental renders: its final score is the cost of a
  // full render of its final state, exactly.
  {
    const StageResult& p = *a.Stage("part");
    EXPECT_EQ(p.score, AlignmentCost(*lib.Get(p.shape), p.camera, p.scale, p.parts, q, s.db, s.align, s.envmap));
    EXPECT_TRUE(std::any_of(p.parts.begin(), p.parts.end(), [](const Eigen::Matrix4d& m) { return !m.isIdentity(); }));
  }

  // JSON round trip.
  const Alignment b = AlignmentResultFromJson(AlignmentResultToJson(a), "test");
  EXPECT_EQ(b.shape_spec, a.shape_spec);
  EXPECT_EQ(b.stages.size(), a.stages.size());
  EXPECT_NEAR((b.camera.R - a.camera.R).norm(), 0.0, 1e-12);
  EXPECT_EQ(b.parts.size(), a.parts.size());
  EXPECT_DOUBLE_EQ(b.view.azimuth, a.view.azimuth);

  // Deterministic.
  const Alignment c = AlignObject(s.db, lib, q, s.align, 1, st, s.envmap);
  EXPECT_EQ(c.camera.R, a.camera.R);
  EXPECT_EQ(c.parts, a.parts);

  // Fine hypotheses: one start is the default path bit for bit; three (the one shape at
  // azimuths 45 degrees apart) keep the lowest fine cost, which is at most the single start's
  // since that start is among them with its own stream, and the stages chain as before.
  {
    AlignmentOptions one = s.align;
    one.fine_hypotheses = 1;
    const Alignment h1 = AlignObject(s.db, lib, q, one, 1, st, s.envmap);
    EXPECT_EQ(h1.camera.R, a.camera.R);
    EXPECT_EQ(h1.parts, a.parts);
    AlignmentOptions three = s.align;
    three.fine_hypotheses = 3;
    const Alignment h3 = AlignObject(s.db, lib, q, three, 1, st, s.envmap);
    ASSERT_NE(h3.Stage("fine"), nullptr);
    EXPECT_LE(h3.Stage("fine")->score, a.Stage("fine")->score);
    EXPECT_DOUBLE_EQ(h3.Stage("part")->start_score, h3.Stage("fine")->score);
    EXPECT_LE(h3.Stage("fine")->score, h3.Stage("fine")->start_score);
    EXPECT_LT(AzimuthErrorDeg(h3.view.azimuth, truth.azimuth), 10.0);
    const StageResult& p = *h3.Stage("part");
    EXPECT_EQ(p.score, AlignmentCost(*lib.Get(p.shape), p.camera, p.scale, p.parts, q, s.db, three, s.envmap));
    const Alignment again = AlignObject(s.db, lib, q, three, 1, st, s.envmap);
    EXPECT_EQ(again.camera.R, h3.camera.R);
    EXPECT_EQ(again.parts, h3.parts);
    // Shorter further starts: still never above the single start's cost.
    three.fine_hypothesis_iterations = 10;
    const Alignment h3s = AlignObject(s.db, lib, q, three, 1, st, s.envmap);
    EXPECT_LE(h3s.Stage("fine")->score, a.Stage("fine")->score);
  }

  // The prior about the coarse start: overwhelming, it keeps fine at the start exactly; the
  // default one lets fine move (the IoU above rose).
  AlignStages fine_only;
  fine_only.part = false;
  AlignmentOptions pinned = s.align;
  pinned.fine_prior = 1000;  // the largest a manifest may set
  const Alignment d = AlignObject(s.db, lib, q, pinned, 1, fine_only, s.envmap);
  EXPECT_EQ(d.Stage("fine")->camera.R, d.Stage("coarse")->camera.R);
  EXPECT_EQ(d.Stage("fine")->camera.t, d.Stage("coarse")->camera.t);
  EXPECT_DOUBLE_EQ(d.Stage("fine")->score, d.Stage("fine")->start_score);
  EXPECT_NE(a.Stage("fine")->camera.R, a.Stage("coarse")->camera.R);
  // The front/rear check keeps a right alignment, and runs between fine and part.
  AlignCostOptions flip;
  flip.flip_check = true;
  const Alignment f = AlignObject(s.db, lib, q, s.align, 1, st, s.envmap, flip);
  ASSERT_NE(f.Stage("flip"), nullptr);
  EXPECT_LT(AzimuthErrorDeg(f.view.azimuth, truth.azimuth), 10.0);
  EXPECT_DOUBLE_EQ(f.Stage("flip")->start_score, f.Stage("fine")->score);
  EXPECT_DOUBLE_EQ(f.Stage("part")->start_score, f.Stage("flip")->score);
  {
    // Inverted (the front/rear vote's second pass), the same fine result is turned: the flip
    // stage holds the pose seen from about 180 degrees round, at the turned pose's cost, and
    // the part stage starts from it.
    AlignStages inv = st;
    inv.invert_flip = true;
    const Alignment g = AlignObject(s.db, lib, q, s.align, 1, inv, s.envmap, flip);
    ASSERT_NE(g.Stage("flip"), nullptr);
    EXPECT_EQ(g.Stage("fine")->camera.R, f.Stage("fine")->camera.R);
    EXPECT_DOUBLE_EQ(g.Stage("flip")->score, f.Stage("flip")->alt_score);
    EXPECT_DOUBLE_EQ(g.Stage("flip")->alt_score, f.Stage("flip")->score);
    const auto centre = [&](const StageResult& r) -> Eigen::Vector3d {
      return r.scale.cwiseProduct(lib.Get(r.shape)->Bounds().Center().cast<double>());
    };
    EXPECT_GT(AzimuthErrorDeg(ViewFromCamera(g.Stage("flip")->camera, centre(*g.Stage("flip"))).azimuth,
                              ViewFromCamera(f.Stage("flip")->camera, centre(*f.Stage("flip"))).azimuth),
              150.0);
    EXPECT_DOUBLE_EQ(g.Stage("part")->start_score, g.Stage("flip")->score);
  }
  // So does its red-rear cue.
  AlignCostOptions red = flip;
  red.flip_red_margin = 0.002;
  red.flip_red_lights = true;
  red.flip_tolerance = 0.25;
  const Alignment r = AlignObject(s.db, lib, q, s.align, 1, st, s.envmap, red);
  ASSERT_NE(r.Stage("flip"), nullptr);
  EXPECT_LT(AzimuthErrorDeg(r.view.azimuth, truth.azimuth), 10.0);
  EXPECT_DOUBLE_EQ(r.Stage("flip")->start_score, r.Stage("fine")->score);
  std::string why;
  AlignCostOptions bad;
  EXPECT_TRUE(bad.Check(&why));
  bad.flip_iterations = -1;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("flip_iterations"), std::string::npos);
  AlignmentOptions negative_prior = s.align;
  negative_prior.fine_prior = -1;
  EXPECT_ANY_THROW(AlignObject(s.db, lib, q, negative_prior, 1, fine_only, s.envmap));
  for (auto spoil : std::vector<std::function<void(AlignCostOptions&)>>{
           [](AlignCostOptions& o) { o.flip_red_margin = -0.1; },
           [](AlignCostOptions& o) { o.flip_end_fraction = 0.5; },
           [](AlignCostOptions& o) { o.flip_end_fraction = 0; },
           [](AlignCostOptions& o) { o.flip_red_min_pixels = -1; }}) {
    bad = AlignCostOptions();
    spoil(bad);
    EXPECT_FALSE(bad.Check(&why));
    EXPECT_NE(why.find("flip_"), std::string::npos) << why;
  }
}

// The part stage's incremental renders (align.cc): a move of part j re-renders only the tiles
// over ScreenRect of j's bounds before and after it, and the result equals a full render of the
// moved scene bit for bit, for moves of every part (in front, behind, off the image).
TEST(ScreenRect, ReRenderingAMovedPartsRectsEqualsAFullRender) {
  Mesh m;
  m.source = "three parts";
  testing::AddBox(&m, Eigen::Vector3f(-0.5f, -0.2f, 0), Eigen::Vector3f(-0.1f, 0.2f, 0.3f), 0, 0);
  testing::AddBox(&m, Eigen::Vector3f(-0.15f, -0.1f, 0.1f), Eigen::Vector3f(0.3f, 0.15f, 0.45f), 0, 1);
  testing::AddBox(&m, Eigen::Vector3f(0.2f, -0.25f, 0), Eigen::Vector3f(0.5f, 0.25f, 0.2f), 0, 2);
  m.materials[0].ks = Eigen::Vector3f(0.4f, 0.4f, 0.4f);  // the specular term too
  m.materials[0].ns = 30.0f;
  RenderScene scene(std::move(m));
  const Camera cam = CameraFromView({30, 20, 2.5, 45, 3, 0, 0}, Eigen::Vector3d(0, 0, 0.2), 96, 80);
  RenderOptions ro;  // the cost's renders: shaded, no AO
  ro.ao_samples = 0;
  ro.geometry = false;
  const auto env = SharedEnvironment("", 0.0);
  // Analytic: a box straight ahead projects into its rect; one behind the camera has none;
  // a part without vertices has an empty one.
  {
    const Camera front = CameraFromView({0, 0, 3, 50, 0, 0, 0}, Eigen::Vector3d::Zero(), 100, 100);
    BoundingBox b;
    b.min = Eigen::Vector3f(-0.1f, -0.1f, -0.1f);
    b.max = Eigen::Vector3f(0.1f, 0.1f, 0.1f);
    const std::optional<cv::Rect> r = align_internal::ScreenRect(front, b);
    ASSERT_TRUE(r.has_value());
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3d p((c & 1) ? 0.1 : -0.1, (c & 2) ? 0.1 : -0.1, (c & 4) ? 0.1 : -0.1);
      const Eigen::Vector2d uv = front.Project(p);
      EXPECT_TRUE(r->contains(cv::Point(static_cast<int>(uv.x()), static_cast<int>(uv.y())))) << *r;
    }
    EXPECT_LT(r->area(), 60 * 60);
    BoundingBox behind = b;
    behind.min = front.Center().cast<float>() - Eigen::Vector3f::Constant(0.05f);
    behind.max = behind.min + Eigen::Vector3f::Constant(0.1f);
    EXPECT_FALSE(align_internal::ScreenRect(front, behind).has_value());
    BoundingBox none;
    none.min.setConstant(std::numeric_limits<float>::infinity());
    none.max.setConstant(-std::numeric_limits<float>::infinity());
    EXPECT_TRUE(align_internal::ScreenRect(front, none)->empty());
  }
  Rng rng(5);
  int partial = 0;
  for (int trial = 0; trial < 40; ++trial) {
    SceneTransforms t;
    t.parts.assign(3, Eigen::Matrix4d::Identity());
    for (auto& p : t.parts) p.topRightCorner<3, 1>() = 0.05 * Eigen::Vector3d(rng.Normal(), rng.Normal(), rng.Normal());
    scene.SetTransforms(t);
    const GBuffer base = Render(scene, cam, ro, *env);
    const int j = trial % 3;
    const std::optional<cv::Rect> before = align_internal::ScreenRect(cam, scene.PartWorldBounds(j));
    Eigen::Matrix4d move = Eigen::Matrix4d::Identity();
    const double a = 0.3 * rng.Normal();
    move.topLeftCorner<2, 2>() << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
    move.topRightCorner<3, 1>() = (trial < 36 ? 0.1 : 1.5) * Eigen::Vector3d(rng.Normal(), rng.Normal(), rng.Normal());
    t.parts[j] = move * t.parts[j];
    scene.SetTransforms(t);
    const GBuffer full = Render(scene, cam, ro, *env);
    const std::optional<cv::Rect> after = align_internal::ScreenRect(cam, scene.PartWorldBounds(j));
    if (!before || !after) continue;  // the part stage renders such moves in full
    GBuffer g = base;
    g.radiance = base.radiance.clone();
    g.alpha = base.alpha.clone();
    g.shadow = base.shadow.clone();
    g.mask = base.mask.clone();
    const cv::Rect w = RenderRegion(scene, cam, ro, *env, *before | *after, &g);
    partial += w.area() < cam.width * cam.height;
    EXPECT_EQ(cv::norm(g.radiance, full.radiance, cv::NORM_INF), 0.0) << "trial " << trial;
    EXPECT_EQ(cv::norm(g.mask, full.mask, cv::NORM_INF), 0.0) << "trial " << trial;
    EXPECT_EQ(cv::norm(g.alpha, full.alpha, cv::NORM_INF), 0.0) << "trial " << trial;
    EXPECT_GT(cv::norm(base.mask, full.mask, cv::NORM_L1), 0.0) << "trial " << trial << ": the move changed nothing";
  }
  EXPECT_GE(partial, 20);  // most moves re-render less than the image
}

TEST(QueryMask, NeverClaimsExcludedPixels) {
  cv::Mat photo(120, 160, CV_8UC3, cv::Scalar(40, 90, 30));
  cv::rectangle(photo, cv::Rect(40, 30, 80, 60), cv::Scalar(200, 200, 220), cv::FILLED);  // the object
  cv::Mat exclude(photo.size(), CV_8UC1, cv::Scalar(0));
  exclude(cv::Rect(90, 20, 50, 80)).setTo(255);  // another instance over its right part
  const Box box{41, 31, 120, 90};
  for (const QueryMaskMethod method : {QueryMaskMethod::kBox, QueryMaskMethod::kGrabCut}) {
    const cv::Mat plain = QueryMask(photo, box, method);
    const cv::Mat m = QueryMask(photo, box, method, exclude);
    EXPECT_EQ(cv::countNonZero(m & exclude), 0) << EnumName(method);
    EXPECT_GT(cv::countNonZero(plain & exclude), 0) << EnumName(method);
    // Outside the excluded part the object is still found: the box's left 50 columns.
    EXPECT_GE(cv::countNonZero(m(cv::Rect(40, 30, 50, 60))), 0.9 * 50 * 60) << EnumName(method);
  }
  const cv::Mat bad(10, 10, CV_8UC1, cv::Scalar(0));
  EXPECT_ANY_THROW(QueryMask(photo, box, QueryMaskMethod::kBox, bad));
}

// GrabCut's frame (MaskFrame) with a known answer. Context: the background's colour that shows
// inside the box (a blue sky beside a car's cabin) appears around the box only beyond a thin
// grey ring, so only a frame wide enough to reach it teaches the background model that blue is
// not the object. Resolution: slits of background two pixels wide across the object vanish
// when the frame is downscaled too far.
TEST(QueryMask, TheFrameSetsContextAndResolution) {
  cv::Mat photo(300, 400, CV_8UC3);
  cv::randn(photo, cv::Scalar::all(0), cv::Scalar::all(6));
  photo += cv::Scalar(170, 60, 20);  // blue background ...
  const cv::Rect box_px(100, 120, 200, 60);
  photo(cv::Rect(94, 114, 212, 72)).setTo(cv::Scalar(128, 128, 128));  // ... but for a grey ring
  cv::Mat truth(photo.size(), CV_8UC1, cv::Scalar(0));
  // The object: a low body over the box's lower two thirds and a cabin over its middle;
  // the box's upper corners are sky.
  const cv::Rect body(100, 140, 200, 40), cabin(160, 120, 80, 20);
  cv::Mat sky = photo(cv::Rect(100, 120, 200, 20));
  cv::randn(sky, cv::Scalar::all(0), cv::Scalar::all(6));
  sky += cv::Scalar(170, 60, 20);
  for (const cv::Rect& r : {body, cabin}) {
    cv::Mat paint = photo(r);
    cv::randn(paint, cv::Scalar::all(0), cv::Scalar::all(6));
    paint += cv::Scalar(40, 200, 230);  // yellow
    truth(r).setTo(1);
  }
  const Box box{101, 121, 300, 180};
  const double thin = MaskIoU(QueryMask(photo, box, QueryMaskMethod::kGrabCut, cv::Mat(), {0.0, 400}), truth);
  const double wide = MaskIoU(QueryMask(photo, box, QueryMaskMethod::kGrabCut, cv::Mat(), {0.5, 400}), truth);
  EXPECT_GT(wide, 0.95);
  EXPECT_GT(wide, thin + 0.05) << "thin frame " << thin;

  // Resolution: grey slits through the yellow body every 20 px.
  cv::Mat slits = truth.clone();
  for (int x = 110; x < 300; x += 20) {
    photo(cv::Rect(x, 140, 2, 40)).setTo(cv::Scalar(170, 60, 20));
    slits(cv::Rect(x, 140, 2, 40)).setTo(0);
  }
  const double fine = MaskIoU(QueryMask(photo, box, QueryMaskMethod::kGrabCut, cv::Mat(), {0.5, 4096}), slits);
  const double coarse = MaskIoU(QueryMask(photo, box, QueryMaskMethod::kGrabCut, cv::Mat(), {0.5, 60}), slits);
  EXPECT_GT(fine, 0.95);
  EXPECT_GT(fine, coarse + 0.03) << "coarse frame " << coarse;
}

// A thin object (a chair-like frame of bars: a third of its box) over a textured background,
// where GrabCut from the box alone has no idea which of the box's pixels are the object's.
TEST(GuidedQueryMask, ASilhouetteSeedFindsAThinObject) {
  cv::Mat photo(160, 200, CV_8UC3);
  cv::Mat noise(photo.size(), CV_8UC3);
  cv::randu(noise, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::GaussianBlur(noise, photo, cv::Size(0, 0), 2.0);
  photo = photo * 0.6 + cv::Scalar(40, 70, 40);  // a greenish, textured background
  // Bright patches in the box between the bars: GrabCut from the box takes them for the
  // object (they are in the box, not around it).
  photo(cv::Rect(72, 86, 56, 40)).setTo(cv::Scalar(200, 200, 190));
  photo(cv::Rect(72, 34, 56, 32)).setTo(cv::Scalar(190, 200, 200));
  cv::Mat truth(photo.size(), CV_8UC1, cv::Scalar(0));
  const cv::Scalar red(30, 30, 210);
  for (const cv::Rect& bar : {cv::Rect(60, 30, 8, 100), cv::Rect(132, 70, 8, 60), cv::Rect(60, 70, 80, 8)}) {
    photo(bar).setTo(red);
    truth(bar).setTo(1);
  }
  const Box box{61, 31, 140, 130};  // tight to the frame: 80 x 100 px, 27% of it is the object
  // The seed: the true silhouette two pixels aside, as a coarse alignment would give.
  cv::Mat seed(photo.size(), CV_8UC1, cv::Scalar(0));
  truth(cv::Rect(0, 0, 198, 160)).copyTo(seed(cv::Rect(2, 0, 198, 160)));
  const cv::Mat guided = GuidedQueryMask(photo, box, seed);
  const cv::Mat from_box = QueryMask(photo, box, QueryMaskMethod::kGrabCut);
  EXPECT_GT(MaskIoU(guided, truth), 0.85);
  EXPECT_GT(MaskIoU(guided, truth), MaskIoU(from_box, truth) + 0.1);
  cv::Mat inside(photo.size(), CV_8UC1, cv::Scalar(0));
  inside(cv::Rect(60, 30, 80, 100)).setTo(1);
  EXPECT_EQ(cv::countNonZero(guided & ~inside), 0);  // never outside the box
  // Excluded pixels are never claimed; an empty seed falls back to GrabCut from the box.
  cv::Mat exclude(photo.size(), CV_8UC1, cv::Scalar(0));
  exclude(cv::Rect(120, 60, 40, 80)).setTo(255);
  EXPECT_EQ(cv::countNonZero(GuidedQueryMask(photo, box, seed, exclude) & exclude), 0);
  const cv::Mat none(photo.size(), CV_8UC1, cv::Scalar(0));
  EXPECT_EQ(cv::countNonZero(GuidedQueryMask(photo, box, none) != from_box), 0);
  EXPECT_ANY_THROW(GuidedQueryMask(photo, box, cv::Mat(10, 10, CV_8UC1, cv::Scalar(0))));
}

TEST(BorderSides, FindsTheSidesOnTheImageBorder) {
  const BoxSides a = BorderSides({1, 30, 80, 120}, 160, 120);
  EXPECT_TRUE(a.left);
  EXPECT_FALSE(a.top);
  EXPECT_FALSE(a.right);
  EXPECT_TRUE(a.bottom);
  const BoxSides b = BorderSides({5, 5, 150, 100}, 160, 120);
  EXPECT_FALSE(b.Any());
}

// An occluded and truncated query: a car rendered over a photo, its left end cut by the image
// border, its right part hidden behind a grey slab (standing in for another instance).
struct OccludedScene {
  ViewParams truth{40.0, 18.0, 2.4, 50.0, 0.0, 0.3, 0.0};  // shift_x 0.3: centre at x = 0.2 W
  Camera camera;
  cv::Mat full_mask;  // the whole car's silhouette in the photo
  cv::Mat clean;      // the photo without the slab
  cv::Mat photo;      // with the slab
  cv::Mat exclude;    // the slab
  cv::Mat visible;    // full_mask minus the slab
  Box box;            // tight to the visible pixels
  // shift_x: where the car's centre is (0.3: cut by the left border; 0: in the middle).
  OccludedScene(const std::string& model, const std::string& envmap, double shift_x = 0.3) {
    truth.shift_x = shift_x;
    Mesh mesh = LoadMesh(model);
    RenderScene scene(mesh);
    const Eigen::Vector3d centre = scene.WorldBounds().Center().cast<double>();
    camera = CameraFromView(truth, centre, 400, 300);
    RenderOptions ro;
    ro.photo = true;
    ro.envmap = envmap;
    ro.ao_samples = 4;
    const GBuffer g = Render(scene, camera, ro);
    cv::Mat bg = ReadImage(DefaultLdaPhotos()[1]);
    cv::resize(bg, bg, cv::Size(400, 300));
    clean = CompositeOverPhoto(g, bg, 1.0);
    full_mask = g.mask != 0;
    const PixelBox fb = MaskBox(full_mask);
    exclude = cv::Mat(clean.size(), CV_8UC1, cv::Scalar(0));
    const int x0 = static_cast<int>(fb.x0 + 0.7 * fb.w);
    const cv::Rect slab(cv::Point(x0, static_cast<int>(fb.y0 + 0.25 * fb.h)), cv::Point(400, 300));
    exclude(slab).setTo(255);
    photo = clean.clone();
    photo(slab).setTo(cv::Scalar(120, 125, 130));
    visible = full_mask & ~exclude;
    const PixelBox vb = MaskBox(visible);
    box = {vb.x0 + 1, vb.y0 + 1, vb.x0 + vb.w, vb.y0 + vb.h};
  }
  // IoU of a render with the truth over the visible part of the photo (not the slab).
  double VisibleIoU(const cv::Mat& render_mask) const { return MaskIoU(render_mask & ~exclude, visible); }
};

TEST(AlignmentCost, IgnoresExcludedPixelsAndTheOutsideOfTruncatedSides) {
  if (!HaveData()) GTEST_SKIP() << "needs sweethome3d-furniture and opencv-doc";
  const SmallSetup& s = SharedSetup();
  const OccludedScene o("sh3d:Scopia/peugeot-308", s.envmap);
  ASSERT_TRUE(BorderSides(o.box, 400, 300).left);  // the car is cut by the left border
  ASSERT_FALSE(BorderSides(o.box, 400, 300).right);
  const Mesh mesh = LoadMesh("sh3d:Scopia/peugeot-308");
  AlignmentOptions ao = s.align;
  ao.mask = QueryMaskMethod::kAnnotation;  // the query mask is the visible silhouette, as annotated
  auto cost = [&](const cv::Mat& photo, const cv::Mat& mask, const cv::Mat& exclude, const BoxSides& trunc,
                  const Camera& cam) {
    AlignQuery q;
    q.photo = photo;
    q.box = o.box;
    q.mask = mask;
    q.exclude = exclude;
    q.truncated = trunc;
    q.image_id = "occluded";
    return AlignmentCost(mesh, cam, Eigen::Vector3d::Ones(), {}, q, s.db, ao, s.envmap);
  };
  BoxSides left;
  left.left = true;
  // The true pose covers the slab, where the visible mask says "not object": penalised without
  // the exclude mask, not with it. With it, the slab's content does not matter: the occluded
  // photo with the visible mask costs what the clean photo with the whole silhouette costs.
  const double plain = cost(o.photo, o.visible, cv::Mat(), left, o.camera);
  const double with = cost(o.photo, o.visible, o.exclude, left, o.camera);
  const double clean = cost(o.clean, o.full_mask, o.exclude, left, o.camera);
  std::printf("true pose: cost %.4f without exclude, %.4f with, %.4f on the clean photo\n", plain, with, clean);
  EXPECT_LT(with, plain - 0.1);
  EXPECT_NEAR(with, clean, 0.1 * (plain - with));
  // The true pose extends past the left border: without the truncation flag the box ring there
  // counts against it.
  const double untruncated = cost(o.photo, o.visible, o.exclude, BoxSides(), o.camera);
  std::printf("true pose with the exclude mask: cost %.4f with the left side truncated, %.4f without\n", with,
              untruncated);
  EXPECT_LT(with, untruncated);
  // A wrong pose still costs more than the true one with both.
  Camera turned = CameraFromView({o.truth.azimuth + 40, o.truth.elevation, o.truth.distance, o.truth.focal_mm, 0,
                                  o.truth.shift_x, 0},
                                 Eigen::Vector3d(RenderScene(mesh).WorldBounds().Center().cast<double>()), 400, 300);
  EXPECT_GT(cost(o.photo, o.visible, o.exclude, left, turned), with);
  AlignQuery bad;
  bad.photo = o.photo;
  bad.box = o.box;
  bad.mask = o.visible;
  bad.exclude = cv::Mat(10, 10, CV_8UC1, cv::Scalar(0));
  EXPECT_THROW(AlignmentCost(mesh, o.camera, Eigen::Vector3d::Ones(), {}, bad, s.db, ao), InputError);
}

// The box-fit term (AlignCostOptions::box_fit_weight): about 0 at the true pose, whose
// silhouette is tight to the box; the complement of the boxes' IoU for a render shrunk inside
// the box. A render that left the box is no hypothesis: it costs RenderCost::kUnseenCost
// whatever the weights, more than any render in place (by its terms it would cost only the
// query's FHOG energies: a thin chair annealed out of the window that way).
TEST(AlignmentCost, BoxFitTermIsOneMinusTheBoxesIoU) {
  if (!HaveData()) GTEST_SKIP() << "needs sweethome3d-furniture and opencv-doc";
  const SmallSetup& s = SharedSetup();
  const OccludedScene o("sh3d:Scopia/peugeot-308", s.envmap, 0.0);
  const Mesh mesh = LoadMesh("sh3d:Scopia/peugeot-308");
  AlignmentOptions ao = s.align;
  ao.mask = QueryMaskMethod::kAnnotation;
  AlignQuery q;
  q.photo = o.clean;
  q.mask = o.full_mask;
  const PixelBox fb = MaskBox(o.full_mask);
  ASSERT_GT(fb.x0, 2);  // the whole car in the photo: no truncated side
  q.box = {fb.x0 + 1, fb.y0 + 1, fb.x0 + fb.w, fb.y0 + fb.h};
  q.image_id = "box-fit";
  AlignCostOptions off, on;
  on.box_fit_weight = 2.0;
  auto delta = [&](const Camera& cam) {
    return AlignmentCost(mesh, cam, Eigen::Vector3d::Ones(), {}, q, s.db, ao, s.envmap, on) -
           AlignmentCost(mesh, cam, Eigen::Vector3d::Ones(), {}, q, s.db, ao, s.envmap, off);
  };
  EXPECT_LT(delta(o.camera), 2.0 * 0.08);  // a few pixels of the window's sampling
  Camera away = o.camera;
  away.cx += 2 * away.width;  // the car far right of the photo: nothing in the window
  const double unseen = AlignmentCost(mesh, away, Eigen::Vector3d::Ones(), {}, q, s.db, ao, s.envmap, on);
  EXPECT_DOUBLE_EQ(unseen, align_internal::RenderCost::kUnseenCost);
  EXPECT_DOUBLE_EQ(delta(away), 0.0);
  // Half the focal length about the car's own image centre: half its size, so the boxes' IoU
  // is about 1/4.
  Camera half = o.camera;
  const double ux = fb.x0 + 0.5 * fb.w, uy = fb.y0 + 0.5 * fb.h;
  half.fx *= 0.5;
  half.fy *= 0.5;
  half.cx = ux - 0.5 * (ux - o.camera.cx);
  half.cy = uy - 0.5 * (uy - o.camera.cy);
  EXPECT_NEAR(delta(half), 2.0 * 0.75, 2.0 * 0.08);
  // Shifted right by 90% of the box's width: a sliver of the car is left in the box, and it
  // is a hypothesis, costing more than the true pose and less than none.
  Camera sliver = o.camera;
  sliver.cx += 0.9 * fb.w;
  const double c_sliver = AlignmentCost(mesh, sliver, Eigen::Vector3d::Ones(), {}, q, s.db, ao, s.envmap, on);
  EXPECT_GT(c_sliver, AlignmentCost(mesh, o.camera, Eigen::Vector3d::Ones(), {}, q, s.db, ao, s.envmap, on));
  EXPECT_LT(c_sliver, 0.1 * unseen);
  on.box_fit_weight = -1;
  std::string why;
  EXPECT_FALSE(on.Check(&why));
  EXPECT_NE(why.find("box_fit_weight"), std::string::npos);
}

TEST(AlignObject, AnOccludedTruncatedQueryOfAnotherShapeAlignsOnItsVisiblePart) {
  if (!HaveData()) GTEST_SKIP() << "needs sweethome3d-furniture and opencv-doc";
  const SmallSetup& s = SharedSetup();
  // seat_leon is not in the database (peugeot-308 only): within-class alignment, not the pose
  // recovery of a known shape.
  const OccludedScene o("sh3d:Scopia/seat_leon", s.envmap);
  ShapeLibrary lib(&s.db);
  AlignQuery q;
  q.photo = o.photo;
  q.box = o.box;
  q.image_id = "occluded";
  q.class_name = "car";
  const Alignment plain = AlignObject(s.db, lib, q, s.align, 1, {}, s.envmap);
  q.exclude = o.exclude;
  q.truncated = BorderSides(o.box, 400, 300);
  const Alignment aware = AlignObject(s.db, lib, q, s.align, 1, {}, s.envmap);
  auto report = [&](const Alignment& a, const char* what, double* iou, double* az) {
    for (const auto& st : a.stages) {
      const cv::Mat m = RenderAlignment(*lib.Get(st.shape), st.camera, st.scale, st.parts, cv::Mat()).mask;
      const Eigen::Vector3d c = st.scale.cwiseProduct(lib.Get(st.shape)->Bounds().Center().cast<double>());
      const ViewParams v = ViewFromCamera(st.camera, c);
      *iou = o.VisibleIoU(m);
      *az = AzimuthErrorDeg(v.azimuth, o.truth.azimuth);
      std::printf("%s %s: visible IoU %.3f, azimuth error %.1f, elevation %.1f (truth %.1f)\n", what,
                  st.name.c_str(), *iou, *az, v.elevation, o.truth.elevation);
    }
  };
  double iou_plain, az_plain, iou_aware, az_aware;
  report(plain, "without", &iou_plain, &az_plain);
  report(aware, "with exclude + truncation", &iou_aware, &az_aware);
  EXPECT_GE(iou_aware, iou_plain - 0.01);
  EXPECT_LE(az_aware, std::max(az_plain, 10.0));
  EXPECT_GE(iou_aware, 0.8);
  EXPECT_LT(az_aware, 20.0);
  // The result never claims the excluded slab in its query mask, and is deterministic.
  const Alignment again = AlignObject(s.db, lib, q, s.align, 1, {}, s.envmap);
  EXPECT_EQ(again.camera.R, aware.camera.R);
  EXPECT_EQ(again.parts, aware.parts);
}

TEST(TurnedCamera, SeesTheObjectFromTheOppositeAzimuth) {
  const Eigen::Vector3d centre(0.02, -0.01, 0.3);
  const ViewParams v{70.0, 12.0, 3.0, 50.0, 4.0, 0.05, -0.02};
  const Camera c = CameraFromView(v, centre, 500, 375);
  const Camera t = TurnedCamera(c, centre);
  const ViewParams w = ViewFromCamera(t, centre);
  EXPECT_NEAR(w.azimuth, 250.0, 1e-6);
  EXPECT_NEAR(w.elevation, v.elevation, 1e-6);
  EXPECT_NEAR(w.distance, v.distance, 1e-6);
  EXPECT_NEAR(w.roll, v.roll, 1e-6);
  // The centre stays where it was in the image, and a point on the front goes to the rear.
  EXPECT_NEAR((t.ToCamera(centre) - c.ToCamera(centre)).norm(), 0.0, 1e-9);
  const Eigen::Vector3d front = centre + Eigen::Vector3d(0, -0.5, 0), rear = centre + Eigen::Vector3d(0, 0.5, 0);
  EXPECT_NEAR((t.ToCamera(front) - c.ToCamera(rear)).norm(), 0.0, 1e-9);
}

// A 64 x 32 "car": grey body, a red rear light at one end, a dark window band.
cv::Mat ToyRadiance(bool light_left) {
  cv::Mat r(32, 64, CV_32FC3, cv::Scalar(0.3f, 0.3f, 0.3f));
  r(cv::Rect(light_left ? 0 : 56, 8, 8, 8)).setTo(cv::Scalar(0.6f, 0.05f, 0.05f));  // RGB
  r(cv::Rect(16, 0, 32, 8)).setTo(cv::Scalar(0.05f, 0.05f, 0.06f));
  return r;
}
// The photo of such a car: sRGB BGR 0..255, body colour `body` (linear RGB).
cv::Mat ToyPhoto(bool light_left, const cv::Vec3f& body) {
  cv::Mat r = ToyRadiance(light_left), out(r.size(), CV_32FC3);
  for (int y = 0; y < r.rows; ++y)
    for (int x = 0; x < r.cols; ++x) {
      cv::Vec3f v = r.at<cv::Vec3f>(y, x);
      if (v == cv::Vec3f(0.3f, 0.3f, 0.3f)) v = body;
      for (int k = 0; k < 3; ++k) out.at<cv::Vec3f>(y, x)[2 - k] = 255.0f * LinearToSrgb(v[k]);
    }
  return out;
}

TEST(AppearanceDistance, TellsWhichEndTheLightIsAtDespiteAnotherPaint) {
  const cv::Mat valid(32, 64, CV_8UC1, cv::Scalar(1));
  const AppearanceWeights w;
  // The render at mean luminance 0.35 would need exposure; the toy's is about 0.25, so a gain
  // applies to the render alone: the same scene still matches exactly in chroma, and luminance
  // (standardised) is invariant to the gain except for sRGB's curve.
  const double same = AppearanceDistance(ToyPhoto(true, {0.3f, 0.3f, 0.3f}), ToyRadiance(true), valid, 8, w);
  const double mirrored = AppearanceDistance(ToyPhoto(false, {0.3f, 0.3f, 0.3f}), ToyRadiance(true), valid, 8, w);
  const double repainted = AppearanceDistance(ToyPhoto(true, {0.1f, 0.15f, 0.4f}), ToyRadiance(true), valid, 8, w);
  const double repainted_mirrored =
      AppearanceDistance(ToyPhoto(false, {0.1f, 0.15f, 0.4f}), ToyRadiance(true), valid, 8, w);
  std::printf("appearance distance: same %.4f, mirrored %.4f, repainted %.4f, repainted mirrored %.4f\n", same,
              mirrored, repainted, repainted_mirrored);
  EXPECT_LT(same, 0.1 * mirrored);
  EXPECT_LT(repainted, repainted_mirrored);
  // Only valid pixels count: with the two light cells invalid, the ends look alike.
  cv::Mat no_ends = valid.clone();
  no_ends(cv::Rect(0, 8, 8, 8)).setTo(0);
  no_ends(cv::Rect(56, 8, 8, 8)).setTo(0);
  EXPECT_NEAR(AppearanceDistance(ToyPhoto(false, {0.3f, 0.3f, 0.3f}), ToyRadiance(true), no_ends, 8, w),
              AppearanceDistance(ToyPhoto(true, {0.3f, 0.3f, 0.3f}), ToyRadiance(true), no_ends, 8, w), 1e-9);
  EXPECT_EQ(AppearanceDistance(ToyPhoto(true, {0.3f, 0.3f, 0.3f}), ToyRadiance(true),
                               cv::Mat(32, 64, CV_8UC1, cv::Scalar(0)), 8, w),
            0.0);
}

TEST(EndRedness, HandComputedEnds) {
  // Four pixels (redness = (R - max(G, B) - |G - B|) / max(R, 60)): rear red (R 200, G 50,
  // B 40: 0.7), rear grey (0), front amber (R 240, G 160, B 0: 0), and one in the middle (R 255:
  // 1), which counts for neither end.
  cv::Mat photo(1, 4, CV_32FC3), pos(1, 4, CV_32FC3);
  photo.at<cv::Vec3f>(0, 0) = {40, 50, 200};
  photo.at<cv::Vec3f>(0, 1) = {128, 128, 128};
  photo.at<cv::Vec3f>(0, 2) = {0, 160, 240};
  photo.at<cv::Vec3f>(0, 3) = {0, 0, 255};
  pos.at<cv::Vec3f>(0, 0) = {0, 0.45f, 0};
  pos.at<cv::Vec3f>(0, 1) = {0, 0.41f, 0};
  pos.at<cv::Vec3f>(0, 2) = {0, -0.45f, 0};
  pos.at<cv::Vec3f>(0, 3) = {0, 0.1f, 0};
  const cv::Mat valid(1, 4, CV_8UC1, cv::Scalar(1));
  const EndRedness e = MeasureEndRedness(photo, pos, valid, -0.3, 0.3);
  EXPECT_EQ(e.rear_pixels, 2);
  EXPECT_EQ(e.front_pixels, 1);
  EXPECT_EQ(e.pixels, 4);
  EXPECT_NEAR(e.rear, 0.35, 1e-6);
  EXPECT_NEAR(e.front, 0.0, 1e-6);
  EXPECT_NEAR(e.Contrast(), 0.35, 1e-6);
  // The body: the upper quartile of {0, 0, 0.7, 1} (lower order statistic, floor(0.75 * 3) = 2)
  // is 0.7, and nothing is redder than 0.7 + 0.4. With the middle pixel grey it is 0: the rear
  // red is a light.
  EXPECT_NEAR(e.body, 0.7, 1e-6);
  EXPECT_EQ(e.rear_lit, 0.0);
  photo.at<cv::Vec3f>(0, 3) = {128, 128, 128};
  const EndRedness f = MeasureEndRedness(photo, pos, valid, -0.3, 0.3);
  EXPECT_NEAR(f.body, 0.0, 1e-6);
  EXPECT_EQ(f.rear_lit, 0.5);
  EXPECT_EQ(f.front_lit, 0.0);
  EXPECT_EQ(f.LightContrast(1), 0.5);
  EXPECT_EQ(f.LightContrast(3), 0.0);  // the rear (2 pixels) counts 0 below 3
  // Dark noise is hardly red: R 10, G 4, B 5 is (5 - 1) / 60; brown (R 120, G 60, B 40) 1/3.
  photo.at<cv::Vec3f>(0, 1) = {5, 4, 10};
  EXPECT_NEAR(MeasureEndRedness(photo, pos, valid, -0.3, 0.3).rear, 0.5 * (0.7 + 4 / 60.0), 1e-6);
  photo.at<cv::Vec3f>(0, 1) = {40, 60, 120};
  EXPECT_NEAR(MeasureEndRedness(photo, pos, valid, -0.3, 0.3).rear, 0.5 * (0.7 + 1 / 3.0), 1e-6);
  // Without a valid front pixel the means have nothing to compare.
  cv::Mat no_front = valid.clone();
  no_front.at<uint8_t>(0, 2) = 0;
  EXPECT_EQ(MeasureEndRedness(photo, pos, no_front, -0.3, 0.3).Contrast(), 0.0);
  EXPECT_THROW(MeasureEndRedness(photo, pos, valid, 0.3, -0.3), std::exception);
}

TEST(EndRedness, AnyLitCountsOnlyTheEndsLightContrastCounts) {
  EndRedness e;
  e.rear_pixels = 30;
  e.front_pixels = 30;
  EXPECT_FALSE(e.AnyLit(20));  // nothing lit: the cue is silent
  e.front_lit = 0.1;
  e.rear_lit = 0.1;
  EXPECT_EQ(e.LightContrast(20), 0.0);  // balanced, but not silent
  EXPECT_TRUE(e.AnyLit(20));
  e.front_lit = 0;
  e.rear_pixels = 10;  // too few pixels to count: its light says nothing
  EXPECT_FALSE(e.AnyLit(20));
  EXPECT_TRUE(e.AnyLit(10));
}

// A 1 x 0.4 x 0.3 box along Y (a car's length axis, the rear towards +Y), seen from
// `azimuth` at `elevation`, and a "photo" of it by the same camera: green background, the box
// painted by paint(surface point) (BGR).
struct ToyBoxPhoto {
  ToyBoxPhoto(double azimuth, double elevation, int w, int h, const std::function<cv::Vec3f(const cv::Vec3f&)>& paint)
      : scene(testing::MakeBox({-0.2f, -0.5f, 0.f}, {0.2f, 0.5f, 0.3f})),
        cam(CameraFromView({azimuth, elevation, 3.0, 50.0, 0.0, 0.0, 0.0}, centre, w, h)) {
    ro.shade = false;
    g = Render(scene, cam, ro);
    photo = cv::Mat(g.mask.size(), CV_32FC3, cv::Scalar(30, 120, 40));
    for (int y = 0; y < photo.rows; ++y)
      for (int x = 0; x < photo.cols; ++x)
        if (g.mask.at<uint8_t>(y, x)) photo.at<cv::Vec3f>(y, x) = paint(g.position.at<cv::Vec3f>(y, x));
    cover = g.mask * 255;
  }
  const Eigen::Vector3d centre{0, 0, 0.15};
  RenderScene scene;
  Camera cam;
  RenderOptions ro;
  GBuffer g;
  cv::Mat photo, cover;
};

TEST(RedRearContrast, TellsTheRearFromTheFrontOfARenderedSideView) {
  // Seen from its left side, grey with its last fifth towards the rear red.
  ToyBoxPhoto t(90.0, 5.0, 160, 80, [](const cv::Vec3f& p) {
    return p[1] > 0.3f ? cv::Vec3f(30, 30, 210) : cv::Vec3f(140, 140, 140);
  });
  const double right = RedRearEnds(t.scene, t.cam, {1, 1, 1}, t.ro, t.photo, t.cover, 0.2).Contrast();
  const double turned =
      RedRearEnds(t.scene, TurnedCamera(t.cam, t.centre), {1, 1, 1}, t.ro, t.photo, t.cover, 0.2).Contrast();
  std::printf("red-rear contrast: as photographed %.3f, turned %.3f\n", right, turned);
  EXPECT_NEAR(right, 180 / 210.0, 0.02);  // the whole rear end red (R 210, G 30, B 30)
  EXPECT_NEAR(turned, -180 / 210.0, 0.05);
  // The stretch moves the ends with the surface: a box twice as long has its rear at y > 0.6.
  const double stretched = RedRearEnds(t.scene, t.cam, {1, 2, 1}, t.ro, t.photo, t.cover, 0.2).Contrast();
  EXPECT_LT(stretched, right);
}

TEST(RedRearContrast, LightsTellARearViewFromAFrontView) {
  // Seen from behind (azimuth 180): only its rear face is in view, grey with two red lights.
  // The means need both ends; the lights against the paint do not.
  ToyBoxPhoto t(180.0, 0.0, 120, 120, [](const cv::Vec3f& p) {
    const bool light = std::abs(std::abs(p[0]) - 0.12f) < 0.06f && std::abs(p[2] - 0.2f) < 0.05f;
    return light ? cv::Vec3f(30, 30, 210) : cv::Vec3f(140, 140, 140);
  });
  const EndRedness right = RedRearEnds(t.scene, t.cam, {1, 1, 1}, t.ro, t.photo, t.cover, 0.2);
  const EndRedness turned = RedRearEnds(t.scene, TurnedCamera(t.cam, t.centre), {1, 1, 1}, t.ro, t.photo, t.cover, 0.2);
  std::printf("rear view: light contrast %.3f, turned %.3f\n", right.LightContrast(20), turned.LightContrast(20));
  EXPECT_EQ(right.front_pixels, 0);
  EXPECT_EQ(right.Contrast(), 0.0);
  EXPECT_GT(right.LightContrast(20), 0.1);
  EXPECT_NEAR(turned.LightContrast(20), -right.LightContrast(20), 1e-9);
  // A red car: the lights are no redder than the paint, so they do not count.
  cv::Mat red_car = t.photo.clone();
  red_car.setTo(cv::Scalar(30, 30, 200), t.g.mask);
  EXPECT_EQ(RedRearEnds(t.scene, t.cam, {1, 1, 1}, t.ro, red_car, t.cover, 0.2).LightContrast(20), 0.0);
}

TEST(FlipTakesTurned, TheCueDecidesWithinTheToleranceAndTheCostWhenTheCueIsSilent) {
  AlignCostOptions co = AlignCostOptions().WithRearLightsCheck();  // tolerance 0.25, margin 0.005
  EXPECT_TRUE(co.flip_silent_by_cost);
  co.flip_silent_by_cost = false;
  const double m = co.flip_red_margin;
  // The cue: the turned one must be lower by more than the margin, within the cost tolerance.
  EXPECT_TRUE(FlipTakesTurned(co, 1.0, 1.2, 0.0, -0.01, m, false));
  EXPECT_FALSE(FlipTakesTurned(co, 1.0, 1.3, 0.0, -0.01, m, false));    // costs 30% more
  EXPECT_FALSE(FlipTakesTurned(co, 1.0, 0.9, 0.0, -0.004, m, false));   // cue within the margin
  EXPECT_FALSE(FlipTakesTurned(co, 1.0, 0.5, -0.01, 0.01, m, false));   // the cue says keep
  // A silent cue keeps the fine result whatever the costs, unless the cost decides then.
  EXPECT_FALSE(FlipTakesTurned(co, 1.0, 0.9, 0.0, 0.0, m, true));
  co.flip_silent_by_cost = true;
  EXPECT_TRUE(FlipTakesTurned(co, 1.0, 0.9, 0.0, 0.0, m, true));
  EXPECT_FALSE(FlipTakesTurned(co, 1.0, 1.0, 0.0, 0.0, m, true));   // a tie keeps it
  EXPECT_FALSE(FlipTakesTurned(co, 1.0, 1.1, 0.0, 0.0, m, true));
  // A cue that speaks is not overruled by the cost.
  EXPECT_FALSE(FlipTakesTurned(co, 1.0, 0.5, -0.01, 0.01, m, false));
  EXPECT_TRUE(FlipTakesTurned(co, 1.0, 1.2, 0.01, -0.01, m, false));
}

TEST(AlignJson, MalformedInputIsAnInputError) {
  EXPECT_THROW(AlignmentResultFromJson(nlohmann::json::parse(R"({"format": "viewaug-alignment"})"), "x.json"),
               InputError);
  EXPECT_THROW(AlignmentResultFromJson(nlohmann::json::parse(R"({"format": "other", "version": 1})"), "x.json"),
               InputError);
}

}  // namespace
}  // namespace viewaug
