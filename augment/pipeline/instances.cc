#include "augment/pipeline/instances.h"

#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "datasets_manifest/voc.h"

namespace viewaug {

namespace fs = std::filesystem;
using nlohmann::json;

InstanceMasks LoadInstanceMasks(const fs::path& png, const ImageRecord& rec) {
  InstanceMasks out;
  const cv::Size size(rec.width, rec.height);
  std::error_code ec;
  if (!png.empty() && fs::exists(png, ec)) {
    const cv::Mat index = ReadIndexMask(png);
    if (index.size() != size)
      throw InputError(Str(png.string(), ": instance mask is ", index.cols, "x", index.rows, " but the annotation says ",
                           rec.width, "x", rec.height));
    if (rec.objects.size() > 254)
      throw InputError(Str(png.string(), ": ", rec.objects.size(), " objects do not fit an 8-bit index mask"));
    out.segmented = true;
    for (size_t k = 0; k < rec.objects.size(); ++k) out.masks.push_back(InstanceMask(index, static_cast<int>(k) + 1));
    return out;
  }
  for (const auto& o : rec.objects) {
    cv::Mat m = cv::Mat::zeros(size, CV_8U);
    // VOC boxes are 1-based inclusive; clip to the image.
    const int x0 = std::clamp(static_cast<int>(o.box.xmin) - 1, 0, rec.width);
    const int y0 = std::clamp(static_cast<int>(o.box.ymin) - 1, 0, rec.height);
    const int x1 = std::clamp(static_cast<int>(o.box.xmax), 0, rec.width);
    const int y1 = std::clamp(static_cast<int>(o.box.ymax), 0, rec.height);
    if (x1 > x0 && y1 > y0) m(cv::Rect(x0, y0, x1 - x0, y1 - y0)).setTo(255);
    out.masks.push_back(m);
  }
  return out;
}

cv::Mat OtherInstancesMask(const InstanceMasks& masks, int k) {
  if (masks.empty()) return {};
  cv::Mat u = cv::Mat::zeros(masks.masks[0].size(), CV_8U);
  for (int j = 0; j < static_cast<int>(masks.masks.size()); ++j)
    if (j != k) u |= masks.masks[j];
  return u;
}

std::string SourceExclusion(const Object& o, const SourceOptions& s) {
  if (s.skip_difficult && o.difficult) return "difficult";
  if (!s.truncated && o.truncated) return "truncated";
  return "";
}

double SourceVisibleShare(const InstanceMasks& masks, int k, const Object& o, const cv::Mat& render,
                          const SourceOptions& s) {
  if (!o.occluded) return 1.0;  // the annotator saw the whole object
  if (!masks.segmented) return s.occluded_share;
  const int total = cv::countNonZero(render);
  if (total == 0) return 0.0;
  // Areas, not overlap: a slightly misaligned render must not read as occlusion (thin chair
  // legs and backs lose most of their overlap to a pixel of misalignment).
  return std::min(1.0, static_cast<double>(cv::countNonZero(masks.masks.at(k))) / total);
}

cv::Mat SourceInpaintRegion(const InstanceMasks& masks, int k, const cv::Mat& render, int dilate_px,
                            int64_t* kept_px) {
  cv::Mat region = render.clone();
  if (masks.segmented) region |= masks.masks.at(k);
  if (dilate_px > 0)
    cv::dilate(region, region,
               cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * dilate_px + 1, 2 * dilate_px + 1)));
  int64_t kept = 0;
  if (!masks.empty()) {
    const cv::Mat others = OtherInstancesMask(masks, k);
    cv::Mat overlap;
    cv::bitwise_and(region, others, overlap);
    kept = cv::countNonZero(overlap);
    region.setTo(0, others);
  }
  if (kept_px) *kept_px = kept;
  return region;
}

Box TightBox(const cv::Mat& mask) {
  const cv::Rect r = cv::boundingRect(mask);
  return {static_cast<double>(r.x + 1), static_cast<double>(r.y + 1), static_cast<double>(r.x + r.width),
          static_cast<double>(r.y + r.height)};
}

ComposedInstances ComposeOtherInstances(const ImageRecord& rec, int source_k, const InstanceMasks& masks,
                                        const cv::Mat& pasted, const CompositeOptions& c, const SourceOptions& s) {
  VA_CHECK(masks.masks.size() == rec.objects.size(), "ComposeOtherInstances: ", masks.masks.size(), " masks for ",
           rec.objects.size(), " objects");
  ComposedInstances out;
  for (int j = 0; j < static_cast<int>(rec.objects.size()); ++j) {
    if (j == source_k) continue;
    const Object& o = rec.objects[j];
    const cv::Mat& m = masks.masks[j];
    VA_CHECK(m.size() == pasted.size(), "ComposeOtherInstances: mask size");
    cv::Mat visible = m.clone();
    visible.setTo(0, pasted);
    const int before = cv::countNonZero(m), after = cv::countNonZero(visible);
    json r = {{"object", j}, {"class", o.name}, {"mask", masks.segmented ? "segmentation" : "box"},
              {"pixels", before}, {"visible_px", after}};
    if (after < c.drop_below_px || after == 0) {
      r["kept"] = false;
      r["reason"] = before == 0 ? "no pixel in its instance mask"
                                : Str(after, " visible pixels left (composite.drop_below_px ", c.drop_below_px, ")");
      out.report.push_back(r);
      continue;
    }
    Object n = o;
    if (after < before) {
      // Covered by the pasted object: the share it keeps of its annotated (visible) silhouette,
      // times the share that silhouette was of the whole object.
      const double base = o.occluded ? s.occluded_share : 1.0;
      const double share = base * after / before;
      n.box = TightBox(visible);
      n.occluded = o.occluded || share < c.occluded_below;
      n.difficult = o.difficult || share < c.difficult_below || n.box.Height() < c.difficult_min_height;
      r["visible_share"] = share;
    }
    r["kept"] = true;
    out.report.push_back(r);
    out.objects.push_back(n);
    out.source_index.push_back(j);
    out.visible.push_back(visible);
  }
  return out;
}

cv::Mat SyntheticIndexMask(const cv::Mat& pasted, const ComposedInstances& others, bool segmented) {
  cv::Mat index = cv::Mat::zeros(pasted.size(), CV_8U);
  for (size_t i = 0; i < others.visible.size(); ++i)
    index.setTo(segmented ? static_cast<int>(i) + 2 : 255, others.visible[i]);
  index.setTo(1, pasted);
  return index;
}

}  // namespace viewaug
