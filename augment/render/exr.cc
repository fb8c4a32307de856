#include "augment/render/exr.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <fstream>
#include <functional>
#include <filesystem>
#include <limits>
#include <vector>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfMatrixAttribute.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfVecAttribute.h>

#include "core/error.h"
#include "core/io.h"

namespace viewaug {
namespace {

namespace fs = std::filesystem;

void Split(const cv::Mat& m, std::vector<cv::Mat>* out) { cv::split(m, *out); }

cv::Mat IntToFloat(const cv::Mat& m) {
  cv::Mat f;
  m.convertTo(f, CV_32F);
  return f;
}

// The channel name -> plane list of a G-buffer (as float planes).
std::map<std::string, cv::Mat> GBufferPlanes(const GBuffer& g) {
  std::map<std::string, cv::Mat> planes;
  auto add3 = [&](const cv::Mat& m, const std::string& base, const char* sfx) {
    std::vector<cv::Mat> c;
    Split(m, &c);
    VA_CHECK(c.size() == 3);
    for (int k = 0; k < 3; ++k) planes[base + "." + sfx[k]] = c[k];
  };
  add3(g.position, "P", "XYZ");
  add3(g.normal, "N", "XYZ");
  add3(g.normal_view, "Nv", "XYZ");
  add3(g.kd, "Kd", "RGB");
  add3(g.ks, "Ks", "RGB");
  add3(g.radiance, "L", "RGB");
  planes["Ns"] = g.ns;
  planes["A"] = g.alpha;
  planes["shadow"] = g.shadow;
  planes["material"] = IntToFloat(g.material);
  planes["part"] = IntToFloat(g.part);
  planes["triangle"] = IntToFloat(g.triangle);
  planes["mask"] = IntToFloat(g.mask);
  planes["depth"] = g.depth;
  return planes;
}

void WriteExr(const std::string& path, const std::map<std::string, cv::Mat>& planes,
              const std::function<void(Imf::Header*)>& extra) {
  VA_CHECK(!planes.empty());
  const cv::Size size = planes.begin()->second.size();
  std::map<std::string, cv::Mat> cont;
  for (const auto& [name, m] : planes) {
    VA_CHECK(m.type() == CV_32F && m.size() == size, Str("EXR channel ", name, " must be CV_32F of one size"));
    cont[name] = m.isContinuous() ? m : m.clone();
  }
  const std::string tmp = TemporaryName(path);  // core/io.h: host and pid, for RemoveStaleTemporaries
  try {
    std::error_code ec;
    const fs::path parent = fs::path(path).parent_path();
    if (!parent.empty()) fs::create_directories(parent, ec);
    Imf::Header header(size.width, size.height);
    header.compression() = Imf::ZIP_COMPRESSION;
    if (extra) extra(&header);
    Imf::FrameBuffer fb;
    for (auto& [name, m] : cont) {
      header.channels().insert(name, Imf::Channel(Imf::FLOAT));
      fb.insert(name, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(m.ptr<float>()), sizeof(float),
                                 sizeof(float) * size.width));
    }
    {
      Imf::OutputFile file(tmp.c_str(), header);
      file.setFrameBuffer(fb);
      file.writePixels(size.height);
    }
    CommitTemporary(tmp, path);  // fsync, rename, fsync the folder (as WriteFileAtomic)
  } catch (const std::exception& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw InputError(Str(path, ": cannot write EXR (", e.what(), ")"));
  }
}

}  // namespace

void WriteExrChannels(const std::string& path, const std::map<std::string, cv::Mat>& planes) {
  WriteExr(path, planes, nullptr);
}

void WriteGBufferExr(const std::string& path, const GBuffer& g) {
  const Camera& c = g.camera;
  WriteExr(path, GBufferPlanes(g), [&](Imf::Header* h) {
    const Imath::M33d k(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
    const Imath::M33d r(c.R(0, 0), c.R(0, 1), c.R(0, 2), c.R(1, 0), c.R(1, 1), c.R(1, 2), c.R(2, 0),
                        c.R(2, 1), c.R(2, 2));
    h->insert("viewaug.K", Imf::M33dAttribute(k));
    h->insert("viewaug.R", Imf::M33dAttribute(r));
    h->insert("viewaug.t", Imf::V3dAttribute(Imath::V3d(c.t.x(), c.t.y(), c.t.z())));
  });
}

namespace {
// OpenEXR allocates each header attribute at the size the file declares before reading it, so a
// few bytes can demand gigabytes (found by exr_fuzz: 1.6 GB for a 600-byte file, minutes under
// ASan). Checks every attribute size of the first header against the file size first.
void CheckExrAttributeSizes(const std::string& path) {
  std::error_code ec;
  const uintmax_t file_size = fs::file_size(path, ec);
  if (ec) return;  // OpenEXR reports it
  std::ifstream in(path, std::ios::binary);
  std::string head(static_cast<size_t>(std::min<uintmax_t>(file_size, 1 << 20)), '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  if (head.size() < 8 || head.compare(0, 4, "\x76\x2f\x31\x01") != 0) return;  // not EXR: OpenEXR says so
  size_t pos = 8;
  auto cstr = [&](std::string* out) {
    const size_t end = head.find('\0', pos);
    if (end == std::string::npos) return false;
    *out = head.substr(pos, end - pos);
    pos = end + 1;
    return true;
  };
  std::string name, type;
  while (cstr(&name) && !name.empty() && cstr(&type) && pos + 4 <= head.size()) {
    int32_t size = 0;
    std::memcpy(&size, head.data() + pos, 4);  // little-endian, as the format
    pos += 4;
    if (size < 0 || pos + static_cast<uint64_t>(size) > file_size)
      throw InputError(Str(path, ": EXR header attribute '", name, "' claims ", size, " bytes, the file holds ", file_size));
    pos += static_cast<size_t>(size);
  }
}

std::map<std::string, cv::Mat> ReadExr(const std::string& path, Imf::Header* header_out) {
  if (!fs::exists(path)) throw InputError(Str(path, ": cannot read EXR (no such file)"));
  CheckExrAttributeSizes(path);
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    if (w <= 0 || h <= 0 || static_cast<int64_t>(w) * h > 100'000'000)
      throw InputError(Str(path, ": EXR data window ", w, "x", h, " is empty or too large"));
    // Every channel is read as a full float plane: bound the total so that a small file whose
    // header claims a large window and many channels cannot take more than 512 MiB.
    int64_t channels = 0;
    for (auto it = file.header().channels().begin(); it != file.header().channels().end(); ++it) ++channels;
    if (static_cast<int64_t>(w) * h * channels > (int64_t{1} << 27))
      throw InputError(Str(path, ": EXR data window ", w, "x", h, " with ", channels,
                           " channels is too large (more than 2^27 samples)"));
    std::map<std::string, cv::Mat> planes;
    Imf::FrameBuffer fb;
    for (auto it = file.header().channels().begin(); it != file.header().channels().end(); ++it) {
      cv::Mat m(h, w, CV_32F);
      char* base = reinterpret_cast<char*>(m.ptr<float>()) -
                   (static_cast<ptrdiff_t>(dw.min.x) + static_cast<ptrdiff_t>(dw.min.y) * w) *
                       static_cast<ptrdiff_t>(sizeof(float));
      fb.insert(it.name(), Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * w, 1, 1, 0.0));
      planes[it.name()] = m;
    }
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    if (header_out) *header_out = file.header();
    return planes;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(Str(path, ": cannot read EXR (", e.what(), ")"));
  }
}

const cv::Mat& Need(const std::map<std::string, cv::Mat>& planes, const std::string& name,
                    const std::string& path) {
  auto it = planes.find(name);
  if (it == planes.end()) throw InputError(Str(path, ": EXR has no channel '", name, "'"));
  return it->second;
}

cv::Mat Merge3(const std::map<std::string, cv::Mat>& planes, const std::string& base,
               const char* sfx, const std::string& path) {
  std::vector<cv::Mat> c;
  for (int k = 0; k < 3; ++k) c.push_back(Need(planes, base + "." + sfx[k], path));
  cv::Mat m;
  cv::merge(c, m);
  return m;
}

cv::Mat ToType(const cv::Mat& f, int type) {
  cv::Mat m;
  f.convertTo(m, type);
  return m;
}
}  // namespace

std::map<std::string, cv::Mat> ReadExrChannels(const std::string& path) {
  return ReadExr(path, nullptr);
}

GBuffer ReadGBufferExr(const std::string& path) {
  Imf::Header header;
  const auto planes = ReadExr(path, &header);
  GBuffer g;
  Camera& c = g.camera;
  const auto* k = header.findTypedAttribute<Imf::M33dAttribute>("viewaug.K");
  const auto* r = header.findTypedAttribute<Imf::M33dAttribute>("viewaug.R");
  const auto* t = header.findTypedAttribute<Imf::V3dAttribute>("viewaug.t");
  if (!k || !r || !t) throw InputError(Str(path, ": EXR has no viewaug camera attributes (not a G-buffer)"));
  const Imath::Box2i dw = header.dataWindow();
  c.width = dw.max.x - dw.min.x + 1;
  c.height = dw.max.y - dw.min.y + 1;
  c.fx = k->value()[0][0];
  c.cx = k->value()[0][2];
  c.fy = k->value()[1][1];
  c.cy = k->value()[1][2];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) c.R(i, j) = r->value()[i][j];
  c.t = Eigen::Vector3d(t->value().x, t->value().y, t->value().z);
  g.position = Merge3(planes, "P", "XYZ", path);
  g.normal = Merge3(planes, "N", "XYZ", path);
  g.normal_view = Merge3(planes, "Nv", "XYZ", path);
  g.kd = Merge3(planes, "Kd", "RGB", path);
  g.ks = Merge3(planes, "Ks", "RGB", path);
  g.radiance = Merge3(planes, "L", "RGB", path);
  g.ns = Need(planes, "Ns", path).clone();
  g.alpha = Need(planes, "A", path).clone();
  g.shadow = Need(planes, "shadow", path).clone();
  g.material = ToType(Need(planes, "material", path), CV_32S);
  g.part = ToType(Need(planes, "part", path), CV_32S);
  g.triangle = ToType(Need(planes, "triangle", path), CV_32S);
  g.mask = ToType(Need(planes, "mask", path), CV_8U);
  g.depth = Need(planes, "depth", path).clone();
  return g;
}

cv::Mat ReadRgbExr(const std::string& path) {
  const auto planes = ReadExr(path, nullptr);
  std::vector<cv::Mat> c;
  for (const char* n : {"R", "G", "B"}) {
    auto it = planes.find(n);
    if (it == planes.end())
      throw InputError(Str(path, ": EXR has no '", n, "' channel (an RGB image is required)"));
    c.push_back(it->second);
  }
  cv::Mat m;
  cv::merge(c, m);
  return m;
}

}  // namespace viewaug
