#include "tests/hardening/hardening_util.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/rng.h"
#include "datasets_manifest/voc.h"

extern char** environ;

namespace viewaug::hardening {

std::string RunResult::Describe() const {
  std::string s = timed_out ? "timed out" : exited ? Str("exit ", exit_code) : Str("signal ", signal);
  std::string tail = err.size() > 2000 ? err.substr(err.size() - 2000) : err;
  return Str(s, " after ", seconds, " s, maxrss ", maxrss_kb / 1024, " MiB; stderr:\n", tail);
}

std::string LastLine(const std::string& text) {
  size_t end = text.size();
  while (end > 0) {
    while (end > 0 && (text[end - 1] == '\n' || text[end - 1] == '\r' || text[end - 1] == ' ')) --end;
    if (end == 0) return "";
    size_t start = text.rfind('\n', end - 1);
    start = start == std::string::npos ? 0 : start + 1;
    return text.substr(start, end - start);
  }
  return "";
}

namespace {
std::string Slurp(const fs::path& p) {
  std::error_code ec;
  if (!fs::exists(p, ec)) return "";
  return ReadFile(p);
}
}  // namespace

RunResult RunViewaug(const std::vector<std::string>& args, const RunOptions& o) {
  static int counter = 0;
  const fs::path cap = fs::temp_directory_path() / Str("viewaug_hard_cap_", ::getpid(), "_", counter++);
  const std::string out_path = cap.string() + ".out", err_path = cap.string() + ".err";
  std::vector<std::string> argv_s = {VIEWAUG_BINARY};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_s;
  for (char** e = environ; *e; ++e) env_s.emplace_back(*e);
  env_s.insert(env_s.end(), o.env.begin(), o.env.end());
  std::vector<char*> envp;
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);

  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(Str("fork: ", std::strerror(errno)));
  if (pid == 0) {
    // Child: only async-signal-safe calls until exec.
    const int fo = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int fe = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fo < 0 || fe < 0) ::_exit(127);
    ::dup2(fo, 1);
    ::dup2(fe, 2);
    ::close(fo);
    ::close(fe);
    if (o.file_size_limit >= 0) {
      // A write past the limit then fails with EFBIG instead of raising SIGXFSZ.
      ::signal(SIGXFSZ, SIG_IGN);
      struct rlimit rl = {static_cast<rlim_t>(o.file_size_limit), static_cast<rlim_t>(o.file_size_limit)};
      ::setrlimit(RLIMIT_FSIZE, &rl);
    }
    ::execve(argv[0], argv.data(), envp.data());
    ::_exit(127);
  }
  RunResult r;
  int status = 0;
  struct rusage ru {};
  for (;;) {
    const pid_t w = ::wait4(pid, &status, WNOHANG, &ru);
    if (w == pid) break;
    if (w < 0 && errno != EINTR) throw std::runtime_error(Str("wait4: ", std::strerror(errno)));
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!r.killed_by_us && ((o.kill_after_s > 0 && t >= o.kill_after_s) ||
                            (o.kill_at_files > 0 && CountFinishedFiles(o.kill_watch_dir) >= o.kill_at_files))) {
      ::kill(pid, SIGKILL);
      r.killed_by_us = true;
    }
    if (t >= o.timeout_s && !r.timed_out) {
      ::kill(pid, SIGKILL);
      r.timed_out = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(o.kill_at_files > 0 ? 1 : 2));
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.maxrss_kb = ru.ru_maxrss;
  if (WIFEXITED(status)) {
    r.exited = true;
    r.exit_code = WEXITSTATUS(status);
    r.killed_by_us = false;  // it finished before the kill landed
  } else if (WIFSIGNALED(status)) {
    r.signal = WTERMSIG(status);
  }
  r.out = Slurp(out_path);
  r.err = Slurp(err_path);
  std::error_code ec;
  fs::remove(out_path, ec);
  fs::remove(err_path, ec);
  return r;
}

cv::Mat TestPhoto(int width, int height, const Box& box, uint64_t seed) {
  Rng rng(seed);
  cv::Mat img(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < 3; ++c) img.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(64 + rng.UniformInt(128));
  cv::rectangle(img, cv::Point(static_cast<int>(box.xmin) - 1, static_cast<int>(box.ymin) - 1),
                cv::Point(static_cast<int>(box.xmax) - 1, static_cast<int>(box.ymax) - 1), cv::Scalar(30, 30, 200),
                cv::FILLED);
  return img;
}

ImageRecord CarRecord(const std::string& id, int width, int height, const Box& box, const std::string& ext) {
  ImageRecord r;
  r.id = id;
  r.filename = id + ext;
  r.width = width;
  r.height = height;
  Object o;
  o.name = "car";
  o.pose = "Left";
  o.box = box;
  ViewParams v;
  v.azimuth = 30;
  v.elevation = 20;
  v.distance = 3;
  v.focal_mm = 50;
  o.viewpoint = v;
  r.objects.push_back(o);
  return r;
}

void WriteTinyVoc(const fs::path& root, const std::string& set, const std::vector<ImageRecord>& records,
                  const std::map<std::string, std::string>& images) {
  fs::create_directories(root / "JPEGImages");
  fs::create_directories(root / "Annotations");
  fs::create_directories(root / "ImageSets" / "Main");
  uint64_t seed = 1;
  for (const auto& r : records) {
    auto it = images.find(r.id);
    if (it != images.end()) {
      WriteFileAtomic(root / "JPEGImages" / r.filename, it->second);
    } else {
      const Box box = r.objects.empty() ? Box{1, 1, 1, 1} : r.objects[0].box;
      std::vector<uchar> buf;
      cv::imencode(".jpg", TestPhoto(r.width, r.height, box, seed++), buf);
      WriteFileAtomic(root / "JPEGImages" / r.filename, std::string(buf.begin(), buf.end()));
    }
  }
  WriteVocDataset(root, set, records, {"car"});
}

void WriteAugmentManifest(const fs::path& path, const fs::path& root, const std::string& set, const fs::path& out,
                          int views, int resolution, int threads) {
  const nlohmann::json m = {
      {"seed", 11},
      {"threads", threads},
      {"datasets", {{{"name", "tiny"}, {"root", root.string()}}}},
      {"classes", {{{"name", "car"}, {"models", {std::string(VIEWAUG_TEST_DATA) + "/meshes/cube.obj"}}}}},
      {"sets", {{"augment", {set}}}},
      {"alignment", {{"source", "annotation"}, {"min_box_px", 8}}},
      {"synthesis", {{"method", "projective"}, {"resolution", resolution}}},
      {"render", {{"ao_samples", 0}}},
      {"views", {{"count", views}, {"elevation", {10, 40}}}},
      {"composite", {{"mode", "paste-inpainted"}}},
      {"output", {{"dir", out.string()}, {"formats", {"voc", "coco", "yolo"}}}}};
  WriteFileAtomic(path, m.dump(2));
}

std::map<std::string, std::string> Snapshot(const fs::path& dir, const std::vector<std::string>& exclude) {
  return testutil::Snapshot(dir, exclude);
}

std::vector<std::string> TemporaryFiles(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.path().filename().string().find(".tmp-") != std::string::npos)
      out.push_back(fs::relative(e.path(), dir).string());
  }
  return out;
}

int CountFinishedFiles(const fs::path& dir) {
  int n = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    // The child renames and creates files meanwhile: errors just end this count early.
    if (it->is_regular_file(ec) && it->path().filename().string().find(".tmp-") == std::string::npos) ++n;
  }
  return n;
}

namespace {
uint32_t Crc32(const std::string& data) {
  uint32_t crc = 0xffffffffu;
  for (unsigned char ch : data) {
    crc ^= ch;
    for (int k = 0; k < 8; ++k) crc = (crc & 1) ? 0xedb88320u ^ (crc >> 1) : crc >> 1;
  }
  return crc ^ 0xffffffffu;
}
void Be32(std::string* s, uint32_t v) {
  for (int k = 3; k >= 0; --k) s->push_back(static_cast<char>((v >> (8 * k)) & 0xff));
}
void Chunk(std::string* png, const std::string& type, const std::string& data) {
  Be32(png, static_cast<uint32_t>(data.size()));
  const std::string body = type + data;
  png->append(body);
  Be32(png, Crc32(body));
}
}  // namespace

namespace {
void Le16(std::string* s, uint32_t v) {
  s->push_back(static_cast<char>(v & 0xff));
  s->push_back(static_cast<char>((v >> 8) & 0xff));
}
void Le32(std::string* s, uint32_t v) {
  Le16(s, v & 0xffff);
  Le16(s, v >> 16);
}
}  // namespace

std::string StoredZip(const std::vector<std::pair<std::string, std::string>>& entries) {
  std::string local, central;
  for (const auto& [name, data] : entries) {
    const uint32_t offset = static_cast<uint32_t>(local.size()), crc = Crc32(data);
    const uint32_t size = static_cast<uint32_t>(data.size());
    Le32(&local, 0x04034b50);
    for (uint32_t v : {10u, 0u, 0u, 0u, 0u}) Le16(&local, v);  // version, flags, stored, time, date
    Le32(&local, crc);
    Le32(&local, size);
    Le32(&local, size);
    Le16(&local, static_cast<uint32_t>(name.size()));
    Le16(&local, 0);
    local += name + data;
    Le32(&central, 0x02014b50);
    for (uint32_t v : {20u, 10u, 0u, 0u, 0u, 0u}) Le16(&central, v);
    Le32(&central, crc);
    Le32(&central, size);
    Le32(&central, size);
    Le16(&central, static_cast<uint32_t>(name.size()));
    for (int k = 0; k < 4; ++k) Le16(&central, 0);  // extra, comment, disk, internal attributes
    Le32(&central, 0);                              // external attributes
    Le32(&central, offset);
    central += name;
  }
  std::string zip = local + central;
  Le32(&zip, 0x06054b50);
  Le16(&zip, 0);
  Le16(&zip, 0);
  Le16(&zip, static_cast<uint32_t>(entries.size()));
  Le16(&zip, static_cast<uint32_t>(entries.size()));
  Le32(&zip, static_cast<uint32_t>(central.size()));
  Le32(&zip, static_cast<uint32_t>(local.size()));
  Le16(&zip, 0);
  return zip;
}

std::string LyingPngHeader(uint32_t width, uint32_t height) {
  std::string png("\x89PNG\r\n\x1a\n", 8);
  std::string ihdr;
  Be32(&ihdr, width);
  Be32(&ihdr, height);
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit RGB, deflate, no filter, no interlace
  Chunk(&png, "IHDR", ihdr);
  // A valid zlib stream of one stored empty block: far fewer bytes than the header promises.
  Chunk(&png, "IDAT", std::string("\x78\x01\x01\x00\x00\xff\xff\x00\x00\x00\x01", 11));
  Chunk(&png, "IEND", "");
  return png;
}

}  // namespace viewaug::hardening
