#include "datasets_manifest/dataset_info.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "datasets_manifest/dataset_text.h"

namespace viewaug {

namespace {
bool IsMultiple(double span, double step) {
  const double k = span / step;
  return std::abs(k - std::round(k)) < 1e-9 && std::round(k) >= 1;
}
}  // namespace

bool DatasetInfoOptions::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = "DatasetInfoOptions." + m;
    return false;
  };
  if (!(azimuth_bin_deg > 0) || !IsMultiple(360.0, azimuth_bin_deg))
    return fail(Str("azimuth_bin_deg ", azimuth_bin_deg, " must be > 0 and divide 360"));
  if (!(elevation_bin_deg > 0)) return fail(Str("elevation_bin_deg ", elevation_bin_deg, " must be > 0"));
  if (!(elevation_min >= -90 && elevation_max <= 90 && elevation_min < elevation_max))
    return fail(Str("elevation range [", elevation_min, ", ", elevation_max,
                    "] must satisfy -90 <= min < max <= 90"));
  if (!IsMultiple(elevation_max - elevation_min, elevation_bin_deg))
    return fail(Str("elevation_bin_deg ", elevation_bin_deg, " must divide the range ",
                    elevation_max - elevation_min));
  return true;
}

int DatasetInfoOptions::AzimuthBins() const {
  return static_cast<int>(std::lround(360.0 / azimuth_bin_deg));
}
int DatasetInfoOptions::ElevationBins() const {
  return static_cast<int>(std::lround((elevation_max - elevation_min) / elevation_bin_deg));
}

int DatasetInfoOptions::AzimuthBin(double az) const {
  const double shifted = az + (azimuth_centered ? 0.5 * azimuth_bin_deg : 0.0);
  double a = std::fmod(shifted, 360.0);
  if (a < 0) a += 360.0;
  const int n = AzimuthBins();
  return std::clamp(static_cast<int>(std::floor(a / azimuth_bin_deg)), 0, n - 1);
}

int DatasetInfoOptions::ElevationBin(double el) const {
  if (!(el >= elevation_min && el <= elevation_max)) return -1;
  const int n = ElevationBins();
  return std::clamp(static_cast<int>(std::floor((el - elevation_min) / elevation_bin_deg)), 0, n - 1);
}

SizeStats ComputeSizeStats(std::vector<double> v) {
  SizeStats s;
  s.count = static_cast<int64_t>(v.size());
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.min = v.front();
  s.max = v.back();
  const size_t n = v.size();
  s.median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  return s;
}

int64_t DatasetInfo::Count(const std::string& cls, int elevation_bin, int azimuth_bin) const {
  const auto it = classes.find(cls);
  if (it == classes.end()) return 0;
  return it->second
      .histogram[static_cast<size_t>(elevation_bin) * options.AzimuthBins() + azimuth_bin];
}

DatasetInfo ComputeDatasetInfo(const std::vector<ImageRecord>& images,
                               const DatasetInfoOptions& options,
                               const std::vector<std::string>& class_names) {
  std::string why;
  if (!options.Check(&why)) throw InputError(why);
  DatasetInfo info;
  info.options = options;
  const size_t bins = static_cast<size_t>(options.AzimuthBins()) * options.ElevationBins();
  info.histogram.assign(bins, 0);
  for (const auto& name : class_names) info.classes[name];
  std::vector<double> widths, heights, areas;
  struct Sizes {
    std::vector<double> w, h, a;
  };
  std::map<std::string, Sizes> class_sizes;
  for (const ImageRecord& r : images) {
    ++info.images;
    if (!r.objects.empty()) ++info.images_with_objects;
    std::set<std::string> in_image;
    for (const Object& o : r.objects) {
      ++info.objects;
      ClassInfo& c = info.classes[o.name];
      if (c.histogram.empty()) c.histogram.assign(bins, 0);
      ++c.objects;
      if (in_image.insert(o.name).second) ++c.images;
      info.truncated += o.truncated;
      info.difficult += o.difficult;
      info.occluded += o.occluded;
      c.truncated += o.truncated;
      c.difficult += o.difficult;
      c.occluded += o.occluded;
      widths.push_back(o.box.Width());
      heights.push_back(o.box.Height());
      areas.push_back(o.box.Area());
      Sizes& cs = class_sizes[o.name];
      cs.w.push_back(o.box.Width());
      cs.h.push_back(o.box.Height());
      cs.a.push_back(o.box.Area());
      if (o.viewpoint) {
        ++info.with_viewpoint;
        ++c.with_viewpoint;
        const int e = options.ElevationBin(o.viewpoint->elevation);
        if (e < 0) {
          ++info.outside_range;
          ++c.outside_range;
        } else {
          const size_t bin = static_cast<size_t>(e) * options.AzimuthBins() +
                             options.AzimuthBin(o.viewpoint->azimuth);
          ++info.histogram[bin];
          ++c.histogram[bin];
        }
      }
    }
  }
  info.width = ComputeSizeStats(std::move(widths));
  info.height = ComputeSizeStats(std::move(heights));
  info.area = ComputeSizeStats(std::move(areas));
  for (auto& [name, c] : info.classes) {
    if (c.histogram.empty()) c.histogram.assign(bins, 0);  // listed classes without objects
    Sizes& cs = class_sizes[name];
    c.width = ComputeSizeStats(std::move(cs.w));
    c.height = ComputeSizeStats(std::move(cs.h));
    c.area = ComputeSizeStats(std::move(cs.a));
  }
  return info;
}

namespace {
double AzimuthLabel(const DatasetInfoOptions& o, int a) { return a * o.azimuth_bin_deg; }
double ElevationLower(const DatasetInfoOptions& o, int e) {
  return o.elevation_min + e * o.elevation_bin_deg;
}
nlohmann::json StatsJson(const SizeStats& s) {
  return {{"min", s.min}, {"median", s.median}, {"max", s.max}};
}
}  // namespace

nlohmann::json DatasetInfoJson(const DatasetInfo& info) {
  const DatasetInfoOptions& o = info.options;
  auto counts_json = [&](const std::vector<int64_t>& hist) {
    nlohmann::json rows = nlohmann::json::array();
    for (int e = 0; e < o.ElevationBins(); ++e) {
      nlohmann::json row = nlohmann::json::array();
      for (int a = 0; a < o.AzimuthBins(); ++a)
        row.push_back(hist[static_cast<size_t>(e) * o.AzimuthBins() + a]);
      rows.push_back(std::move(row));
    }
    return rows;
  };
  nlohmann::json classes = nlohmann::json::object();
  for (const auto& [name, c] : info.classes)
    classes[name] = {{"objects", c.objects},
                     {"images", c.images},
                     {"difficult", c.difficult},
                     {"truncated", c.truncated},
                     {"occluded", c.occluded},
                     {"with_viewpoint", c.with_viewpoint},
                     {"difficult_share", c.DifficultShare()},
                     {"truncated_share", c.TruncatedShare()},
                     {"occluded_share", c.OccludedShare()},
                     {"box",
                      {{"width", StatsJson(c.width)},
                       {"height", StatsJson(c.height)},
                       {"area", StatsJson(c.area)}}},
                     {"viewpoint_histogram",
                      {{"counts", counts_json(c.histogram)}, {"outside_range", c.outside_range}}}};
  nlohmann::json az = nlohmann::json::array(), el = nlohmann::json::array();
  for (int a = 0; a < o.AzimuthBins(); ++a) az.push_back(AzimuthLabel(o, a));
  for (int e = 0; e < o.ElevationBins(); ++e) el.push_back(ElevationLower(o, e));
  return {{"root", info.root},
          {"set", info.set},
          {"images", info.images},
          {"images_with_objects", info.images_with_objects},
          {"objects", info.objects},
          {"truncated", info.truncated},
          {"difficult", info.difficult},
          {"occluded", info.occluded},
          {"with_viewpoint", info.with_viewpoint},
          {"classes", std::move(classes)},
          {"box",
           {{"width", StatsJson(info.width)},
            {"height", StatsJson(info.height)},
            {"area", StatsJson(info.area)}}},
          {"viewpoint_histogram",
           {{"azimuth_bin_deg", o.azimuth_bin_deg},
            {"azimuth_centered", o.azimuth_centered},
            {"elevation_bin_deg", o.elevation_bin_deg},
            {"elevation_min", o.elevation_min},
            {"elevation_max", o.elevation_max},
            {"azimuth_bins", std::move(az)},
            {"elevation_bins", std::move(el)},
            {"counts", counts_json(info.histogram)},
            {"outside_range", info.outside_range}}}};
}

std::string DatasetInfoText(const DatasetInfo& info) {
  const DatasetInfoOptions& o = info.options;
  std::ostringstream s;
  s << "dataset " << info.root << ", set " << info.set << "\n";
  s << "images: " << info.images << " (" << info.images_with_objects << " with objects)\n";
  s << "objects: " << info.objects << " (truncated " << info.truncated << ", difficult "
    << info.difficult << ", occluded " << info.occluded << ", with viewpoint "
    << info.with_viewpoint << ")\n\n";
  // Counts, then the shares of the class's objects in percent.
  auto pct = [](double share) {
    std::ostringstream p;
    p << std::fixed << std::setprecision(1) << 100.0 * share << "%";
    return p.str();
  };
  s << std::left << std::setw(16) << "class" << std::right << std::setw(9) << "objects"
    << std::setw(9) << "images" << std::setw(11) << "difficult" << std::setw(11) << "truncated"
    << std::setw(10) << "occluded" << std::setw(11) << "viewpoint" << std::setw(8) << "diff%"
    << std::setw(8) << "trunc%" << std::setw(8) << "occl%" << "\n";
  for (const auto& [name, c] : info.classes)
    s << std::left << std::setw(16) << name << std::right << std::setw(9) << c.objects
      << std::setw(9) << c.images << std::setw(11) << c.difficult << std::setw(11) << c.truncated
      << std::setw(10) << c.occluded << std::setw(11) << c.with_viewpoint << std::setw(8)
      << pct(c.DifficultShare()) << std::setw(8) << pct(c.TruncatedShare()) << std::setw(8)
      << pct(c.OccludedShare()) << "\n";
  auto stats = [&](const char* name, const SizeStats& st) {
    s << name << ": min " << FormatNumber(st.min) << ", median " << FormatNumber(st.median)
      << ", max " << FormatNumber(st.max) << "\n";
  };
  s << "\n";
  stats("box width (px)  ", info.width);
  stats("box height (px) ", info.height);
  stats("box area (px^2) ", info.area);
  if (info.with_viewpoint == 0) {
    s << "\nno object has a viewpoint\n";
    return s.str();
  }
  // One table (non-empty elevation rows only) per histogram.
  auto table = [&](const std::vector<int64_t>& hist) {
    auto count = [&](int e, int a) { return hist[static_cast<size_t>(e) * o.AzimuthBins() + a]; };
    s << std::setw(8) << "el\\az";
    for (int a = 0; a < o.AzimuthBins(); ++a) s << std::setw(6) << FormatNumber(AzimuthLabel(o, a));
    s << "\n";
    for (int e = o.ElevationBins() - 1; e >= 0; --e) {
      int64_t row = 0;
      for (int a = 0; a < o.AzimuthBins(); ++a) row += count(e, a);
      if (row == 0) continue;
      s << std::setw(8) << FormatNumber(ElevationLower(o, e));
      for (int a = 0; a < o.AzimuthBins(); ++a) s << std::setw(6) << count(e, a);
      s << "\n";
    }
  };
  s << "\nviewpoints: azimuth bins of " << FormatNumber(o.azimuth_bin_deg) << " deg"
    << (o.azimuth_centered ? " centred on" : " starting at") << " the column label; elevation"
    << " bins of " << FormatNumber(o.elevation_bin_deg) << " deg from the row label up";
  if (info.outside_range) s << "; " << info.outside_range << " outside the elevation range";
  s << "\n";
  table(info.histogram);
  int with_views = 0;
  for (const auto& [name, c] : info.classes) with_views += c.with_viewpoint > 0;
  if (with_views > 1 || (with_views == 1 && info.classes.size() > 1)) {
    for (const auto& [name, c] : info.classes) {
      if (c.with_viewpoint == 0) continue;
      s << "\nviewpoints of class " << name << ": " << c.with_viewpoint << " of " << c.objects
        << " objects";
      if (c.outside_range) s << "; " << c.outside_range << " outside the elevation range";
      s << "\n";
      table(c.histogram);
    }
  }
  return s.str();
}

cv::Mat PlotViewpointHistogram(const DatasetInfo& info, const std::string& cls) {
  const DatasetInfoOptions& o = info.options;
  const int na = o.AzimuthBins();
  const ClassInfo* ci = nullptr;
  if (!cls.empty()) {
    const auto it = info.classes.find(cls);
    VA_CHECK(it != info.classes.end(), "PlotViewpointHistogram: no class '", cls, "'");
    ci = &it->second;
  }
  const std::vector<int64_t>& hist = ci ? ci->histogram : info.histogram;
  const int64_t with_viewpoint = ci ? ci->with_viewpoint : info.with_viewpoint;
  const int64_t outside_range = ci ? ci->outside_range : info.outside_range;
  const int64_t objects = ci ? ci->objects : info.objects;
  auto count_at = [&](int e, int a) { return hist[static_cast<size_t>(e) * na + a]; };
  int e_lo = 0, e_hi = o.ElevationBins() - 1;
  int64_t max_count = 0;
  if (with_viewpoint > outside_range) {
    e_lo = o.ElevationBins();
    e_hi = -1;
    for (int e = 0; e < o.ElevationBins(); ++e)
      for (int a = 0; a < na; ++a)
        if (count_at(e, a) > 0) {
          e_lo = std::min(e_lo, e);
          e_hi = std::max(e_hi, e);
          max_count = std::max(max_count, count_at(e, a));
        }
  }
  const int rows = e_hi - e_lo + 1;
  const int cw = std::max(36, 720 / na), ch = std::clamp(480 / rows, 28, 60);
  const int left = 110, top = 70, bottom = 90, right = 130;
  const int gw = cw * na, gh = ch * rows;
  cv::Mat img(top + gh + bottom, left + gw + right, CV_8UC3, cv::Scalar(255, 255, 255));
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  const cv::Scalar black(0, 0, 0), grey(200, 200, 200);
  auto text_centered = [&](cv::Mat& m, const std::string& t, cv::Point c, double scale,
                           const cv::Scalar& col, int thick = 1) {
    int base = 0;
    const cv::Size sz = cv::getTextSize(t, font, scale, thick, &base);
    cv::putText(m, t, {c.x - sz.width / 2, c.y + sz.height / 2}, font, scale, col, thick, cv::LINE_AA);
  };
  // Colour of a count: viridis over [1, max]; empty cells light grey.
  cv::Mat lut(1, 256, CV_8UC1);
  for (int i = 0; i < 256; ++i) lut.at<uint8_t>(i) = static_cast<uint8_t>(i);
  cv::Mat colors;
  cv::applyColorMap(lut, colors, cv::COLORMAP_VIRIDIS);
  auto color_of = [&](int64_t c) {
    const int i = max_count > 0 ? static_cast<int>(std::lround(255.0 * c / max_count)) : 0;
    return colors.at<cv::Vec3b>(0, i);
  };
  for (int r = 0; r < rows; ++r) {
    const int e = e_hi - r;  // top row = highest elevation
    for (int a = 0; a < na; ++a) {
      const int64_t c = count_at(e, a);
      const cv::Rect cell(left + a * cw, top + r * ch, cw, ch);
      const cv::Vec3b col = c > 0 ? color_of(c) : cv::Vec3b(235, 235, 235);
      cv::rectangle(img, cell, cv::Scalar(col[0], col[1], col[2]), cv::FILLED);
      cv::rectangle(img, cell, grey, 1);
      if (c > 0) {
        const double lum = 0.114 * col[0] + 0.587 * col[1] + 0.299 * col[2];
        text_centered(img, std::to_string(c), {cell.x + cw / 2, cell.y + ch / 2}, 0.45,
                      lum < 128 ? cv::Scalar(255, 255, 255) : black);
      }
    }
  }
  cv::rectangle(img, cv::Rect(left, top, gw, gh), black, 1);
  // Azimuth ticks: labels at bin centres (centred bins) or at bin starts.
  for (int a = 0; a < na; ++a) {
    const int x = o.azimuth_centered ? left + a * cw + cw / 2 : left + a * cw;
    cv::line(img, {x, top + gh}, {x, top + gh + 5}, black);
    text_centered(img, FormatNumber(AzimuthLabel(o, a)), {x, top + gh + 16}, 0.4, black);
  }
  if (!o.azimuth_centered) text_centered(img, "360", {left + gw, top + gh + 16}, 0.4, black);
  text_centered(img, "azimuth (deg): 0 front, 90 left side, 180 rear, 270 right side",
                {left + gw / 2, top + gh + 45}, 0.5, black);
  // Elevation ticks at bin edges.
  for (int r = 0; r <= rows; ++r) {
    const int y = top + r * ch;
    cv::line(img, {left - 5, y}, {left, y}, black);
    const std::string t = FormatNumber(ElevationLower(o, e_hi + 1 - r));
    int base = 0;
    const cv::Size sz = cv::getTextSize(t, font, 0.4, 1, &base);
    cv::putText(img, t, {left - 8 - sz.width, y + sz.height / 2}, font, 0.4, black, 1, cv::LINE_AA);
  }
  {  // vertical axis title, drawn horizontally then rotated
    const std::string t = "elevation (deg)";
    int base = 0;
    const cv::Size sz = cv::getTextSize(t, font, 0.5, 1, &base);
    cv::Mat label(sz.height + 8, sz.width + 8, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(label, t, {4, sz.height + 2}, font, 0.5, black, 1, cv::LINE_AA);
    cv::Mat rot;
    cv::rotate(label, rot, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int x = 20, y = std::max(0, top + gh / 2 - rot.rows / 2);
    if (y + rot.rows <= img.rows) rot.copyTo(img(cv::Rect(x, y, rot.cols, rot.rows)));
  }
  const std::string title = Str(ci ? cls + " viewpoints of " : "viewpoints of ",
                                info.set.empty() ? "dataset" : "set " + info.set, ": ",
                                with_viewpoint, " of ", objects, " objects");
  text_centered(img, title, {img.cols / 2, 22}, 0.6, black, 1);
  text_centered(img,
                Str("cells: ", FormatNumber(o.azimuth_bin_deg), " x ",
                    FormatNumber(o.elevation_bin_deg), " deg, count of objects"),
                {img.cols / 2, 46}, 0.45, black);
  // Colour bar.
  const int bx = left + gw + 30, bw = 20;
  for (int y = 0; y < gh; ++y) {
    const int i = 255 - (255 * y) / std::max(1, gh - 1);
    const cv::Vec3b c = colors.at<cv::Vec3b>(0, i);
    cv::line(img, {bx, top + y}, {bx + bw, top + y}, cv::Scalar(c[0], c[1], c[2]));
  }
  cv::rectangle(img, cv::Rect(bx, top, bw, gh), black, 1);
  cv::putText(img, std::to_string(max_count), {bx + bw + 5, top + 10}, font, 0.4, black, 1, cv::LINE_AA);
  cv::putText(img, "0", {bx + bw + 5, top + gh}, font, 0.4, black, 1, cv::LINE_AA);
  return img;
}

}  // namespace viewaug
