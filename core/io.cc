#include "core/io.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"

namespace viewaug {

std::string ReadFile(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(Str(path.string(), ": file not found"));
  if (fs::is_directory(path, ec)) throw InputError(Str(path.string(), ": is a folder, not a file"));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(Str(path.string(), ": cannot open (", std::strerror(errno), ")"));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError(Str(path.string(), ": read error"));
  return ss.str();
}

void WriteFileAtomic(const fs::path& path, const std::string& data) {
  static std::atomic<uint64_t> counter{0};
  std::error_code ec;
  if (path.has_parent_path()) {
    fs::create_directories(path.parent_path(), ec);
    if (ec) throw InputError(Str(path.parent_path().string(), ": cannot create folder (", ec.message(), ")"));
  }
  const fs::path tmp = path.string() + Str(".tmp-", ::getpid(), "-", counter++);
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw InputError(Str(path.string(), ": cannot write (", std::strerror(errno), ")"));
  const size_t n = data.empty() ? 0 : std::fwrite(data.data(), 1, data.size(), f);
  const int write_errno = errno;
  const bool ok = n == data.size() && std::fflush(f) == 0;
  const int flush_errno = errno;
  if (std::fclose(f) != 0 || !ok) {
    fs::remove(tmp, ec);
    throw InputError(Str(path.string(), ": cannot write (",
                         std::strerror(n != data.size() ? write_errno : flush_errno), ")"));
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw InputError(Str(path.string(), ": cannot rename into place (", ec.message(), ")"));
  }
}

cv::Mat ReadImage(const fs::path& path, bool color) {
  const std::string bytes = ReadFile(path);
  if (bytes.empty()) throw InputError(Str(path.string(), ": empty file, not an image"));
  const cv::Mat buf(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data()));
  // Guard against headers that claim huge sizes before OpenCV allocates for them.
  cv::Mat img;
  try {
    img = cv::imdecode(buf, color ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    throw InputError(Str(path.string(), ": cannot decode image (", e.err, ")"));
  }
  if (img.empty()) throw InputError(Str(path.string(), ": not a readable image (corrupt, truncated, too large or unknown format)"));
  // libjpeg decodes a truncated JPEG with only a warning (the missing rows come out grey), so
  // check the end-of-image marker: it must follow the last start-of-scan (byte stuffing keeps
  // both markers out of entropy-coded data; embedded thumbnails come before the main scans).
  if (bytes.size() >= 3 && bytes.compare(0, 3, "\xFF\xD8\xFF") == 0) {
    const size_t sos = bytes.rfind("\xFF\xDA"), eoi = bytes.rfind("\xFF\xD9");
    if (eoi == std::string::npos || (sos != std::string::npos && eoi < sos))
      throw InputError(Str(path.string(), ": truncated JPEG (no end-of-image marker after the last scan)"));
  }
  if (static_cast<int64_t>(img.cols) * img.rows > kMaxImagePixels)
    throw InputError(Str(path.string(), ": image too large (", img.cols, "x", img.rows, ")"));
  return img;
}

void WriteImage(const fs::path& path, const cv::Mat& image, int jpeg_quality) {
  VA_CHECK(!image.empty(), "writing an empty image to ", path.string());
  std::string ext = path.extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(c));
  std::vector<int> params;
  if (ext == ".jpg" || ext == ".jpeg") params = {cv::IMWRITE_JPEG_QUALITY, jpeg_quality};
  if (ext == ".png") params = {cv::IMWRITE_PNG_COMPRESSION, 6};
  std::vector<uchar> out;
  if (!cv::imencode(ext, image, out, params))
    throw InputError(Str(path.string(), ": cannot encode image as ", ext));
  WriteFileAtomic(path, std::string(out.begin(), out.end()));
}

}  // namespace viewaug
