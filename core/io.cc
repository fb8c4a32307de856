#include "core/io.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <limits>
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

const std::string& TemporaryHostName() {
  static const std::string host = [] {
    char buf[256] = {};
    if (::gethostname(buf, sizeof(buf) - 1) != 0 || buf[0] == '\0') return std::string("unknown-host");
    std::string h(buf);
    for (char& c : h)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_') c = '_';
    return h;
  }();
  return host;
}

std::string TemporaryName(const fs::path& path) {
  static std::atomic<uint64_t> counter{0};
  return Str(path.string(), ".tmp-", TemporaryHostName(), "-", ::getpid(), "-", counter++);
}

namespace {

// fsync of an open descriptor, retried on EINTR. Returns 0 or the errno.
int SyncFd(int fd) {
  while (::fsync(fd) != 0) {
    if (errno != EINTR) return errno;
  }
  return 0;
}

// fsyncs a folder so that a rename into it survives a power cut. Returns 0 or the errno
// (EINVAL/ENOTSUP: the file system cannot sync folders, which is not an error).
int SyncFolder(const fs::path& dir) {
  const int fd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return errno;
  int err = SyncFd(fd);
  ::close(fd);
  if (err == EINVAL || err == ENOTSUP) err = 0;
  return err;
}

// Writes all of `data` to `fd`, retrying short writes and EINTR. Returns 0 or the errno.
int WriteAll(int fd, const std::string& data) {
  size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    done += static_cast<size_t>(n);
  }
  return 0;
}

// Renames the synced `tmp` to `path` and syncs the folder, so the rename itself is on disk
// before a caller (a resumed run) relies on the file. Removes `tmp` on failure.
void RenameAndSyncFolder(const fs::path& tmp, const fs::path& path) {
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    const std::string msg = ec.message();
    fs::remove(tmp, ec);
    throw InputError(Str(path.string(), ": cannot rename into place (", msg, ")"));
  }
  if (const int err = SyncFolder(path.parent_path()))
    throw InputError(Str(path.string(), ": cannot sync its folder to disk (", std::strerror(err), ")"));
}

}  // namespace

void CommitTemporary(const fs::path& tmp, const fs::path& path) {
  const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
  int err = fd < 0 ? errno : SyncFd(fd);
  if (fd >= 0) ::close(fd);
  if (err) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw InputError(Str(path.string(), ": cannot sync to disk (", std::strerror(err), ")"));
  }
  RenameAndSyncFolder(tmp, path);
}

void WriteFileAtomic(const fs::path& path, const std::string& data) {
  std::error_code ec;
  if (path.has_parent_path()) {
    fs::create_directories(path.parent_path(), ec);
    if (ec) throw InputError(Str(path.parent_path().string(), ": cannot create folder (", ec.message(), ")"));
  }
  const fs::path tmp = TemporaryName(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) throw InputError(Str(path.string(), ": cannot write (", std::strerror(errno), ")"));
  int err = WriteAll(fd, data);
  // The data must be on disk before the rename makes it visible under the final name.
  if (!err) err = SyncFd(fd);
  if (::close(fd) != 0 && !err) err = errno;
  if (err) {
    fs::remove(tmp, ec);
    throw InputError(Str(path.string(), ": cannot write (", std::strerror(err), ")"));
  }
  RenameAndSyncFolder(tmp, path);
}

int RemoveStaleTemporaries(const fs::path& dir) {
  const std::string marker = ".tmp-" + TemporaryHostName() + "-";
  auto digits = [](const std::string& s) {
    return !s.empty() && s.size() <= 18 && s.find_first_not_of("0123456789") == std::string::npos;
  };
  std::error_code ec;
  std::vector<fs::path> stale;
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    const std::string name = it->path().filename().string();
    // NAME.tmp-HOST-PID-N, parsed from the end (TemporaryHostName has no '-').
    const size_t last = name.rfind('-');
    if (last == std::string::npos || last == 0 || !digits(name.substr(last + 1))) continue;
    const size_t before = name.rfind('-', last - 1);
    if (before == std::string::npos || !digits(name.substr(before + 1, last - before - 1))) continue;
    if (before + 1 < marker.size() || name.compare(before + 1 - marker.size(), marker.size(), marker) != 0)
      continue;
    const long long pid = std::stoll(name.substr(before + 1, last - before - 1));
    if (pid <= 0 || pid > std::numeric_limits<pid_t>::max()) continue;
    if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) stale.push_back(it->path());
  }
  int removed = 0;
  for (const auto& p : stale) removed += fs::remove(p, ec) ? 1 : 0;
  return removed;
}

cv::Mat ReadImage(const fs::path& path, bool color) {
  std::error_code ec;
  const uintmax_t size = fs::file_size(path, ec);
  if (!ec && size > static_cast<uintmax_t>(kMaxImageFileBytes))
    throw InputError(Str(path.string(), ": image file too large (", size, " bytes; at most ", kMaxImageFileBytes, ")"));
  const std::string bytes = ReadFile(path);
  if (bytes.size() > static_cast<size_t>(kMaxImageFileBytes))  // grew since file_size
    throw InputError(Str(path.string(), ": image file too large (", bytes.size(), " bytes)"));
  if (bytes.empty()) throw InputError(Str(path.string(), ": empty file, not an image"));
  const cv::Mat buf(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data()));
  // Guard against headers that claim huge sizes before OpenCV allocates for them.
  cv::Mat img;
  try {
    // The pixels as stored, whatever an EXIF Orientation tag says: annotations (VOC boxes and
    // <size>) refer to them, as the VOC devkit reads images (OpenCV would rotate).
    img = cv::imdecode(buf, (color ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE) | cv::IMREAD_IGNORE_ORIENTATION);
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
