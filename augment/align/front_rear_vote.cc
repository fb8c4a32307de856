#include "augment/align/front_rear_vote.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <Eigen/Cholesky>
#include <opencv2/imgproc.hpp>

#include "core/camera.h"
#include "core/error.h"
#include "core/log.h"
#include "core/parallel.h"
#include "detectors/features/fhog.h"

namespace viewaug {

bool FrontRearVoteOptions::Check(std::string* why) const {
  if (cells < 9 || cell_size < 2) {
    if (why) *why = Str("FrontRearVoteOptions: cells ", cells, " must be >= 9 and cell_size ", cell_size, " >= 2");
    return false;
  }
  if (!(sigma_azimuth > 0) || !(sigma_elevation > 0) || !(min_weight >= 0) || !(regularization > 0) ||
      !(threshold >= 0) || !std::isfinite(sigma_azimuth + sigma_elevation + min_weight + regularization + threshold)) {
    if (why)
      *why = "FrontRearVoteOptions: sigma_azimuth, sigma_elevation, regularization must be > 0, min_weight and "
             "threshold >= 0";
    return false;
  }
  if (rounds < 1 || factor_memory_mb < 1) {
    if (why) *why = Str("FrontRearVoteOptions: rounds ", rounds, " and factor_memory_mb ", factor_memory_mb, " must be >= 1");
    return false;
  }
  return true;
}

namespace {

struct Grid {
  int rows, cols;  // the box's cells (the map has one more ring)
  bool operator<(const Grid& o) const { return rows != o.rows ? rows < o.rows : cols < o.cols; }
};

// The box's grid: about `cells` cells of the box's aspect, at most max_side - 2 a side.
Grid BoxGrid(const Box& b, int cells, int max_side) {
  const double aspect = b.Width() / std::max(1.0, b.Height());
  int rows = std::max(1, static_cast<int>(std::lround(std::sqrt(cells / aspect))));
  int cols = std::max(1, static_cast<int>(std::lround(cells / static_cast<double>(rows))));
  rows = std::min(rows, max_side - 2);
  cols = std::min(cols, max_side - 2);
  return {rows, cols};
}

// FHOG of the grey crop of the box grown by two cells a side (one is the ring FHOG drops),
// resampled to (cols + 4) x (rows + 4) cells: a (rows + 2) x (cols + 2) map. Outside the photo
// the crop repeats its border. Not features.h's window sampling (sub-pixel bilinear, and its own
// grid rule): with it the vote mended 3 swaps and made 1 where this one mends 8 and makes 2
// (viewbench-cars, seed 1, session 22), likely because a crop is shrunk several times over here
// and area averaging (INTER_AREA) keeps its gradients from aliasing.
FhogMap CropFeatures(const cv::Mat& grey, const Box& b, Grid g, int cell_size, bool mirror) {
  const double cw = b.Width() / g.cols, ch = b.Height() / g.rows;
  // VOC boxes are 1-based inclusive: pixels [xmin - 1, xmax) 0-based.
  const int x0 = static_cast<int>(std::floor(b.xmin - 1 - 2 * cw)), y0 = static_cast<int>(std::floor(b.ymin - 1 - 2 * ch));
  const int x1 = static_cast<int>(std::ceil(b.xmax + 2 * cw)), y1 = static_cast<int>(std::ceil(b.ymax + 2 * ch));
  const int cx0 = std::clamp(x0, 0, grey.cols - 1), cy0 = std::clamp(y0, 0, grey.rows - 1);
  const int cx1 = std::clamp(x1, cx0 + 1, grey.cols), cy1 = std::clamp(y1, cy0 + 1, grey.rows);
  cv::Mat crop;
  cv::copyMakeBorder(grey(cv::Rect(cx0, cy0, cx1 - cx0, cy1 - cy0)), crop, std::max(0, cy0 - y0),
                     std::max(0, y1 - cy1), std::max(0, cx0 - x0), std::max(0, x1 - cx1), cv::BORDER_REPLICATE);
  cv::Mat sized;
  cv::resize(crop, sized, cv::Size((g.cols + 4) * cell_size, (g.rows + 4) * cell_size), 0, 0, cv::INTER_AREA);
  if (mirror) cv::flip(sized, sized, 1);
  FhogMap m = ComputeFhog(sized, cell_size);
  VA_CHECK(m.rows == g.rows + 2 && m.cols == g.cols + 2);
  return m;
}

// What is wrong with a photo or a box as the vote's input ("" = nothing), for the caller's message:
// the photo must be 8-bit grey, BGR or BGRA, the box finite, non-empty and meeting the photo.
std::string PhotoProblem(const cv::Mat& photo) {
  if (photo.empty()) return "is empty";
  if (photo.depth() != CV_8U || (photo.channels() != 1 && photo.channels() != 3 && photo.channels() != 4))
    return "is not 8-bit grey, BGR or BGRA";
  return "";
}
std::string BoxProblem(const Box& b, const cv::Mat& photo) {
  if (std::isfinite(b.xmin + b.ymin + b.xmax + b.ymax) && b.Width() >= 1 && b.Height() >= 1 && b.xmax >= 1 &&
      b.ymax >= 1 && b.xmin <= photo.cols && b.ymin <= photo.rows)
    return "";
  return Str("box (", b.xmin, ", ", b.ymin, ", ", b.xmax, ", ", b.ymax, ") is empty or outside the ", photo.cols, "x",
             photo.rows, " photo");
}

// The grey image of a photo PhotoProblem accepts (the photo itself when it is grey).
cv::Mat ToGrey(const cv::Mat& photo) {
  if (photo.channels() == 1) return photo;
  cv::Mat grey;
  cv::cvtColor(photo, grey, photo.channels() == 3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
  return grey;
}

double Wrap360(double a) {
  a = std::fmod(a, 360.0);
  return a < 0 ? a + 360 : a;
}

// Every object's features (and its mirror's) on every grid that an object of its group needs,
// whitened: u = L^-1 y with Sigma = L L^T of that grid. In the whitened space the LDA of the
// header is a dot product: w^T (x - m) = (L^-1 D)^T (L^-1 (x - m)) and w^T D = |L^-1 D|^2 for
// D = mu_a - mu_b (means commute with L^-1; mu of the statistics cancels). Each grid's Sigma
// (n^2 doubles, 200 MB for 160 cells) lives only while its crops are whitened (one triangular
// solve with every crop as a column).
class VoteTables {
 public:
  VoteTables(const std::vector<VoteObject>& objects, const LdaWhitener& whitener, const FrontRearVoteOptions& o)
      : objects_(objects), o_(o) {
    std::string why;
    if (!o.Check(&why)) throw InputError(why);
    const int n = static_cast<int>(objects.size());
    const WhiteningStats& stats = whitener.stats();
    const int max_side = stats.max_offset;
    if (max_side < 3) throw InputError("FrontRearVote: the whitening statistics allow no 3 x 3 template");
    if (stats.channels != kFhogChannels || stats.mu.size() != kFhogChannels)
      throw InputError(Str("FrontRearVote: the whitening statistics have ", stats.channels, " channels, not FHOG's ",
                           kFhogChannels));
    std::vector<cv::Mat> grey(n);
    table_of_.resize(n);
    std::map<std::pair<int, Grid>, int> table;  // (group, grid) -> table
    for (int i = 0; i < n; ++i) {
      const VoteObject& ob = objects[i];
      if (!ob.photo) throw InputError(Str("FrontRearVote: object ", i, " has no photo"));
      if (const std::string why = PhotoProblem(*ob.photo); !why.empty())
        throw InputError(Str("FrontRearVote: object ", i, "'s photo ", why));
      if (const std::string why = BoxProblem(ob.box, *ob.photo); !why.empty())
        throw InputError(Str("FrontRearVote: object ", i, "'s ", why));
      grey[i] = ToGrey(*ob.photo);
      const auto key = std::make_pair(ob.group, BoxGrid(ob.box, o.cells, max_side));
      table_of_[i] = table.emplace(key, static_cast<int>(table.size())).first->second;
    }
    std::vector<std::pair<int, Grid>> keys(table.size());
    for (const auto& [k, t] : table) keys[t] = k;
    const int mirrors = o.mirror ? 2 : 1;
    {
      // Every crop of a group is held whitened on every grid of the group: say so when that is large.
      std::map<int, int> group_size;
      for (const VoteObject& ob : objects) ++group_size[ob.group];
      double bytes = 0;
      for (const auto& [group, g] : keys)
        bytes += 8.0 * mirrors * group_size[group] * (g.rows + 2) * (g.cols + 2) * stats.channels;
      if (bytes > 2.0 * (1 << 30))
        LogWarning("front/rear vote: holds about ", std::lround(bytes / (1 << 20)), " MB of whitened crops (", n,
                   " objects on ", keys.size(), " grids); fewer cells (", o.cells, ") lower it");
    }
    white_.assign(keys.size(), std::vector<Eigen::VectorXd>(2 * n));
    // One grid at a time per thread, within the memory bound: its crops' features, Sigma's
    // factor, the whitening.
    MemoryBudget budget(static_cast<size_t>(o.factor_memory_mb) << 20);
    ParallelFor(0, static_cast<int64_t>(keys.size()), [&](int64_t t) {
      const auto& [group, g] = keys[t];
      std::vector<int> cols;  // 2 j + m of every crop of the group
      for (int j = 0; j < n; ++j)
        if (objects[j].group == group)
          for (int m = 0; m < mirrors; ++m) cols.push_back(2 * j + m);
      const int rows = g.rows + 2, cells_c = g.cols + 2;
      const Eigen::Index dim = static_cast<Eigen::Index>(rows) * cells_c * stats.channels;
      Eigen::MatrixXd y(dim, static_cast<Eigen::Index>(cols.size()));
      for (size_t c = 0; c < cols.size(); ++c) {
        const int j = cols[c] / 2;
        const FhogMap f = CropFeatures(grey[j], objects[j].box, g, o.cell_size, cols[c] % 2 == 1);
        VA_CHECK(static_cast<Eigen::Index>(f.data.size()) == dim);
        for (Eigen::Index d = 0; d < dim; ++d) y(d, static_cast<Eigen::Index>(c)) = f.data[d];
      }
      const MemoryReservation hold(&budget, whitener.BatchBytes(rows, cells_c));
      Eigen::MatrixXd sigma = BuildSigma(stats, rows, cells_c, whitener.lambda());
      Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(sigma);  // factorised in place: one n^2 matrix
      if (llt.info() != Eigen::Success)
        throw InputError(Str("FrontRearVote: Sigma of ", rows, "x", cells_c, " cells is not positive definite; raise "
                             "the regularization (", whitener.lambda(), ")"));
      llt.matrixL().solveInPlace(y);
      for (size_t c = 0; c < cols.size(); ++c) white_[t][cols[c]] = y.col(static_cast<Eigen::Index>(c));
    });
  }

  // Margins with the objects' labels azimuth[i].
  std::vector<double> Margins(const std::vector<double>& azimuth) const {
    const int n = static_cast<int>(objects_.size());
    std::vector<double> margins(n, 0.0);
    ParallelFor(0, n, [&](int64_t i) {
      const VoteObject& ob = objects_[i];
      const std::vector<Eigen::VectorXd>& tab = white_[table_of_[i]];
      const Eigen::VectorXd& x = tab[2 * i];
      // The kernel-weighted mean about (az0, the object's elevation) of the other objects' crops.
      auto mean = [&](double az0, double* weight) {
        Eigen::VectorXd mu = Eigen::VectorXd::Zero(x.size());
        double total = 0;
        for (int j = 0; j < n; ++j) {
          if (j == i || objects_[j].group != ob.group) continue;
          for (int m = 0; m < (o_.mirror ? 2 : 1); ++m) {
            const double az = m == 0 ? azimuth[j] : Wrap360(-azimuth[j]);
            const double da = AzimuthErrorDeg(az, az0) / o_.sigma_azimuth;
            const double de = (objects_[j].elevation - ob.elevation) / o_.sigma_elevation;
            const double w = std::exp(-0.5 * (da * da + de * de));
            if (w < 1e-4) continue;
            mu += w * tab[2 * j + m];
            total += w;
          }
        }
        *weight = total;
        if (total > 0) mu /= total;
        return mu;
      };
      double wa = 0, wb = 0;
      const Eigen::VectorXd mu_a = mean(azimuth[i], &wa), mu_b = mean(Wrap360(azimuth[i] + 180), &wb);
      if (wa < o_.min_weight || wb < o_.min_weight) return;
      const Eigen::VectorXd delta = mu_a - mu_b;
      const double sep = delta.squaredNorm();
      if (!(sep > 0)) return;
      margins[i] = delta.dot(x - 0.5 * (mu_a + mu_b)) / std::sqrt(sep);
    });
    return margins;
  }

 private:
  const std::vector<VoteObject>& objects_;
  const FrontRearVoteOptions& o_;
  std::vector<int> table_of_;                         // object -> its table
  std::vector<std::vector<Eigen::VectorXd>> white_;   // [table][2 j + mirrored]: whitened crop
};

}  // namespace

bool FlipTurnable(double score, double alt_score, double flip_tolerance) {
  return alt_score <= score * (1 + flip_tolerance);
}

cv::Mat VoteCrop(const cv::Mat& photo, const Box& box, Box* crop_box) {
  if (const std::string why = PhotoProblem(photo); !why.empty()) throw InputError(Str("VoteCrop: the photo ", why));
  if (const std::string why = BoxProblem(box, photo); !why.empty()) throw InputError(Str("VoteCrop: ", why));
  const Box& b = box;
  // CropFeatures reads [floor(xmin - 1 - 2 cw), ceil(xmax + 2 cw)) with cw = width / cols <= width.
  const int x0 = std::clamp(static_cast<int>(std::floor(b.xmin - 2 - 2 * b.Width())), 0, photo.cols - 1);
  const int y0 = std::clamp(static_cast<int>(std::floor(b.ymin - 2 - 2 * b.Height())), 0, photo.rows - 1);
  const int x1 = std::clamp(static_cast<int>(std::ceil(b.xmax + 1 + 2 * b.Width())), x0 + 1, photo.cols);
  const int y1 = std::clamp(static_cast<int>(std::ceil(b.ymax + 1 + 2 * b.Height())), y0 + 1, photo.rows);
  const cv::Mat part = photo(cv::Rect(x0, y0, x1 - x0, y1 - y0));
  // A copy either way: the crop must not keep the whole photo alive.
  const cv::Mat grey = photo.channels() == 1 ? part.clone() : ToGrey(part);
  *crop_box = b;
  crop_box->xmin -= x0;
  crop_box->xmax -= x0;
  crop_box->ymin -= y0;
  crop_box->ymax -= y0;
  return grey;
}

std::optional<VoteObject> VoteObjectOf(const Alignment& a, const cv::Mat* photo, double flip_tolerance, int group) {
  const StageResult* flip = a.Stage("flip");
  if (!flip) return std::nullopt;
  VoteObject v;
  v.photo = photo;
  v.box = a.box;
  v.azimuth = a.view.azimuth;
  v.elevation = a.view.elevation;
  v.group = group;
  v.turnable = FlipTurnable(flip->score, flip->alt_score, flip_tolerance);
  return v;
}

std::vector<double> FrontRearMargins(const std::vector<VoteObject>& objects, const LdaWhitener& whitener,
                                     const FrontRearVoteOptions& options) {
  std::vector<double> azimuth;
  for (const VoteObject& o : objects) azimuth.push_back(o.azimuth);
  return VoteTables(objects, whitener, options).Margins(azimuth);
}

nlohmann::json FrontRearVoteReport(const std::vector<VoteObject>& objects, const FrontRearVote& vote,
                                   const std::vector<std::pair<std::string, int>>& ids) {
  VA_CHECK(ids.size() == objects.size() && vote.turn.size() == objects.size() && vote.margin.size() == objects.size(),
           "FrontRearVoteReport: ", objects.size(), " objects, ", ids.size(), " ids, ", vote.turn.size(), " turns");
  nlohmann::json voters = nlohmann::json::array();
  int turned = 0;
  for (size_t i = 0; i < objects.size(); ++i) {
    turned += vote.turn[i];
    voters.push_back({{"image", ids[i].first}, {"object", ids[i].second}, {"azimuth", objects[i].azimuth},
                      {"elevation", objects[i].elevation}, {"turnable", objects[i].turnable},
                      {"margin", vote.margin[i]}, {"turned", static_cast<bool>(vote.turn[i])}});
  }
  return {{"objects", objects.size()}, {"rounds", vote.rounds}, {"turned", turned}, {"voters", voters}};
}

FrontRearVote VoteFrontRear(const std::vector<VoteObject>& objects, const WhiteningStats& image_stats,
                            const FrontRearVoteOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw InputError(why);
  const LdaWhitener whitener(image_stats, options.regularization);
  const VoteTables tables(objects, whitener, options);
  const int n = static_cast<int>(objects.size());
  FrontRearVote out;
  out.turn.assign(n, false);
  for (out.rounds = 0; out.rounds < options.rounds;) {
    std::vector<double> azimuth(n);
    for (int i = 0; i < n; ++i) azimuth[i] = Wrap360(objects[i].azimuth + (out.turn[i] ? 180 : 0));
    out.margin = tables.Margins(azimuth);
    ++out.rounds;
    int changes = 0;
    for (int i = 0; i < n; ++i)
      if ((objects[i].turnable || out.turn[i]) && out.margin[i] < -options.threshold) {
        out.turn[i] = !out.turn[i];
        ++changes;
      }
    if (changes == 0) break;
  }
  return out;
}

}  // namespace viewaug
