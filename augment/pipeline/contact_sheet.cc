#include "augment/pipeline/contact_sheet.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/io.h"

namespace viewaug {

cv::Mat MakeContactSheet(const std::vector<ImageRecord>& records, const std::filesystem::path& images_dir,
                         const ContactSheetOptions& o) {
  std::vector<std::filesystem::path> paths;
  for (const auto& r : records) paths.push_back(images_dir / r.filename);
  return MakeContactSheet(records, paths, o);
}

cv::Mat MakeContactSheet(const std::vector<ImageRecord>& records, const std::vector<std::filesystem::path>& paths,
                         const ContactSheetOptions& o) {
  VA_CHECK(o.columns > 0 && o.thumb_width > 0);
  VA_CHECK(records.size() == paths.size());
  std::vector<cv::Mat> thumbs;
  int cell_h = 1;
  for (size_t i = 0; i < records.size(); ++i) {
    const ImageRecord& r = records[i];
    cv::Mat img = ReadImage(paths[i]);
    const double s = static_cast<double>(o.thumb_width) / img.cols;
    cv::Mat t;
    cv::resize(img, t, cv::Size(o.thumb_width, std::max(1, static_cast<int>(std::lround(img.rows * s)))), 0, 0,
               cv::INTER_AREA);
    for (const auto& obj : r.objects) {
      if (o.draw_boxes) {
        // VOC boxes are 1-based inclusive: pixel columns xmin-1 .. xmax-1.
        const cv::Point p0(static_cast<int>((obj.box.xmin - 1) * s), static_cast<int>((obj.box.ymin - 1) * s));
        const cv::Point p1(static_cast<int>(obj.box.xmax * s), static_cast<int>(obj.box.ymax * s));
        cv::rectangle(t, p0, p1, obj.difficult ? cv::Scalar(0, 200, 255) : cv::Scalar(0, 255, 0), 1);
      }
      if (o.draw_labels && obj.viewpoint) {
        // At the object's own box (inside its lower-left corner, kept in the thumbnail), so that
        // each instance of a multi-object image shows its own view.
        const std::string label = Str(static_cast<int>(std::lround(obj.viewpoint->azimuth)), "/",
                                      static_cast<int>(std::lround(obj.viewpoint->elevation)));
        const cv::Point at(std::clamp(static_cast<int>((obj.box.xmin - 1) * s) + 2, 2, std::max(2, t.cols - 40)),
                           std::clamp(static_cast<int>(obj.box.ymax * s) - 4, 12, std::max(12, t.rows - 4)));
        cv::putText(t, label, at, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 3);
        cv::putText(t, label, at, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 255, 255), 1);
      }
    }
    if (o.draw_labels) {
      cv::putText(t, r.id, cv::Point(4, 14), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 3);
      cv::putText(t, r.id, cv::Point(4, 14), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 255, 255), 1);
    }
    cell_h = std::max(cell_h, t.rows);
    thumbs.push_back(t);
  }
  const int cols = std::max(1, std::min<int>(o.columns, static_cast<int>(thumbs.size())));
  const int rows = static_cast<int>((thumbs.size() + cols - 1) / cols);
  const int gap = 2;
  cv::Mat sheet(std::max(1, rows * (cell_h + gap)), cols * (o.thumb_width + gap), CV_8UC3, cv::Scalar(40, 40, 40));
  for (size_t i = 0; i < thumbs.size(); ++i) {
    const int x = static_cast<int>(i % cols) * (o.thumb_width + gap);
    const int y = static_cast<int>(i / cols) * (cell_h + gap);
    thumbs[i].copyTo(sheet(cv::Rect(x, y, thumbs[i].cols, thumbs[i].rows)));
  }
  return sheet;
}

}  // namespace viewaug
