#include "datasets_manifest/pascal3d.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include <matio.h>
#include <zlib.h>

#include "core/error.h"
#include "core/io.h"
#include "core/parallel.h"
#include "datasets_manifest/dataset_text.h"

namespace viewaug {

bool Pascal3dOptions::Check(std::string* why) const {
  if (!(cad_longest_side > 0) || !std::isfinite(cad_longest_side)) {
    if (why) *why = Str("Pascal3dOptions.cad_longest_side ", cad_longest_side, " must be > 0");
    return false;
  }
  if (!(default_viewport > 0) || !std::isfinite(default_viewport)) {
    if (why) *why = Str("Pascal3dOptions.default_viewport ", default_viewport, " must be > 0");
    return false;
  }
  return true;
}

ViewParams Pascal3dToView(const Pascal3dViewpoint& vp, int width, int height,
                          const Pascal3dOptions& options) {
  VA_CHECK(width > 0 && height > 0);
  VA_CHECK(vp.distance > 0 && vp.focal > 0 && vp.viewport > 0 && std::abs(vp.elevation) <= 90);
  ViewParams v;
  v.azimuth = std::fmod(vp.azimuth, 360.0);
  if (v.azimuth < 0) v.azimuth += 360.0;
  v.elevation = vp.elevation;
  v.distance = vp.distance / options.cad_longest_side;
  v.roll = -vp.theta;
  const double W = width, H = height;
  v.focal_mm = vp.focal * vp.viewport * kSensorWidthMm / W;
  const double cx = vp.px - 0.5, cy = vp.py - 0.5;  // 1-based pixel centres -> ours
  v.shift_x = (0.5 * W - cx) / W;
  v.shift_y = (cy - 0.5 * H) / W;
  return v;
}

Pascal3dViewpoint ViewToPascal3d(const ViewParams& v, int width, int height,
                                 const Pascal3dOptions& options) {
  VA_CHECK(width > 0 && height > 0);
  VA_CHECK(v.distance > 0 && v.focal_mm > 0);
  const double W = width, H = height;
  Pascal3dViewpoint p;
  p.azimuth = v.azimuth;
  p.elevation = v.elevation;
  p.distance = v.distance * options.cad_longest_side;
  p.focal = 1;
  p.viewport = v.focal_mm * W / kSensorWidthMm;
  p.theta = -v.roll;
  p.px = 0.5 * W - v.shift_x * W + 0.5;
  p.py = 0.5 * H + v.shift_y * W + 0.5;
  return p;
}

namespace {

struct MatCloser {
  void operator()(mat_t* m) const { Mat_Close(m); }
};
struct VarFreer {
  void operator()(matvar_t* v) const { Mat_VarFree(v); }
};

// matio reports problems of corrupt files through its log (stderr by default); our errors say
// what went wrong, so its messages are dropped.
void QuietMatio() {
  static const bool once = [] {
    Mat_LogInitFunc("viewaug", [](int, char*) {});
    return true;
  }();
  (void)once;
}

size_t NumElements(const matvar_t* v) {
  if (!v || v->rank <= 0 || !v->dims) return 0;
  size_t n = 1;
  for (int i = 0; i < v->rank; ++i) n *= v->dims[i];
  return n;
}

// The field of struct element `index`, or nullptr when the variable is not a struct, has no
// such field, or the field is empty ([] in MATLAB).
matvar_t* Field(matvar_t* s, const char* name, size_t index = 0) {
  if (!s || s->class_type != MAT_C_STRUCT || index >= NumElements(s)) return nullptr;
  matvar_t* f = Mat_VarGetStructFieldByName(s, name, index);
  if (!f || NumElements(f) == 0) return nullptr;
  return f;
}

std::optional<std::string> AsString(const matvar_t* v) {
  if (!v || v->class_type != MAT_C_CHAR || !v->data) return std::nullopt;
  const size_t n = NumElements(v);
  std::string s;
  if (v->data_size == 1) {
    s.assign(static_cast<const char*>(v->data), n);
  } else if (v->data_size == 2) {
    const auto* p = static_cast<const uint16_t*>(v->data);
    for (size_t i = 0; i < n; ++i) s += p[i] < 128 ? char(p[i]) : '?';
  } else {
    return std::nullopt;
  }
  return s;
}

// Every element as a double (column-major), or nullopt for a non-numeric variable.
std::optional<std::vector<double>> AsNumbers(const matvar_t* v) {
  if (!v || !v->data || v->isComplex) return std::nullopt;
  const size_t n = NumElements(v);
  // matio sizes `data` from the file's own tag; a corrupt file can claim fewer bytes.
  if (v->data_size <= 0 || v->nbytes < n * static_cast<size_t>(v->data_size)) return std::nullopt;
  std::vector<double> out(n);
  auto copy = [&](auto* p) {
    for (size_t i = 0; i < n; ++i) out[i] = static_cast<double>(p[i]);
  };
  switch (v->class_type) {
    case MAT_C_DOUBLE: copy(static_cast<const double*>(v->data)); break;
    case MAT_C_SINGLE: copy(static_cast<const float*>(v->data)); break;
    case MAT_C_INT8: copy(static_cast<const int8_t*>(v->data)); break;
    case MAT_C_UINT8: copy(static_cast<const uint8_t*>(v->data)); break;
    case MAT_C_INT16: copy(static_cast<const int16_t*>(v->data)); break;
    case MAT_C_UINT16: copy(static_cast<const uint16_t*>(v->data)); break;
    case MAT_C_INT32: copy(static_cast<const int32_t*>(v->data)); break;
    case MAT_C_UINT32: copy(static_cast<const uint32_t*>(v->data)); break;
    case MAT_C_INT64: copy(static_cast<const int64_t*>(v->data)); break;
    case MAT_C_UINT64: copy(static_cast<const uint64_t*>(v->data)); break;
    default: return std::nullopt;
  }
  return out;
}

struct Ctx {
  std::string file;
  [[noreturn]] void Fail(const std::string& where, const std::string& problem) const {
    throw InputError(Str(file, ": ", where, ": ", problem));
  }
  double Scalar(matvar_t* s, const char* name, size_t index, const std::string& where) const {
    matvar_t* f = Field(s, name, index);
    if (!f) Fail(where, Str("field '", name, "' is missing or empty"));
    const auto v = AsNumbers(f);
    if (!v || v->size() != 1) Fail(where, Str("field '", name, "' is not a numeric scalar"));
    if (!std::isfinite((*v)[0])) Fail(where, Str("field '", name, "' is not finite"));
    return (*v)[0];
  }
  std::optional<double> OptScalar(matvar_t* s, const char* name, size_t index,
                                  const std::string& where) const {
    if (!Field(s, name, index)) return std::nullopt;
    return Scalar(s, name, index, where);
  }
  bool Flag(matvar_t* s, const char* name, size_t index, const std::string& where) const {
    const auto v = OptScalar(s, name, index, where);
    if (!v) return false;
    if (*v != 0 && *v != 1) Fail(where, Str("field '", name, "' is ", FormatNumber(*v), ", not 0 or 1"));
    return *v == 1;
  }
  // A text field: nullopt when absent or empty, an error when it holds something else.
  std::optional<std::string> OptText(matvar_t* s, const char* name, size_t index,
                                     const std::string& where) const {
    matvar_t* f = Field(s, name, index);
    if (!f) return std::nullopt;
    const auto t = AsString(f);
    if (!t) Fail(where, Str("field '", name, "' is not text"));
    return t;
  }
};

// True when the file lists a variable called `name` (read or not).
bool ListsVariable(const fs::path& path, const char* name) {
  std::unique_ptr<mat_t, MatCloser> mat(Mat_Open(path.c_str(), MAT_ACC_RDONLY));
  if (!mat) return false;
  for (int guard = 0; guard < 100000; ++guard) {
    std::unique_ptr<matvar_t, VarFreer> v(Mat_VarReadNextInfo(mat.get()));
    if (!v) return false;
    if (v->name && std::strcmp(v->name, name) == 0) return true;
  }
  return false;
}

// A record is a few kB; anything far larger is not one (and is not read into memory).
constexpr uintmax_t kMaxRecordBytes = 64u << 20;

// MAT 5 files: matio reads a truncated or corrupt compressed variable leniently (the fields past
// the damage come back empty or zero, which would surface as misleading field errors or silently
// wrong values), so the element structure is checked first: every top-level element must lie
// inside the file, and every compressed one must inflate to the end of its zlib stream (whose
// Adler-32 check catches corrupt bytes). Returns what is wrong, or nullopt. Files that are not
// MAT 5 (MAT 7.3 is HDF5, which checks itself; garbage, which Mat_Open rejects) pass.
std::optional<std::string> Mat5Damage(const std::string& b) {
  if (b.size() < 128) return std::nullopt;
  const bool swap = b[126] == 'M' && b[127] == 'I';
  if (!swap && !(b[126] == 'I' && b[127] == 'M')) return std::nullopt;
  auto u16 = [&](size_t at) {
    const uint16_t v = uint8_t(b[at]) | uint16_t(uint8_t(b[at + 1])) << 8;
    return swap ? uint16_t(v >> 8 | v << 8) : v;
  };
  auto u32 = [&](const char* p) {
    uint32_t v;
    std::memcpy(&v, p, 4);
    return swap ? __builtin_bswap32(v) : v;
  };
  if (u16(124) != 0x0100) return std::nullopt;  // 0x0200: MAT 7.3 (HDF5)
  size_t at = 128;
  for (int var = 1; at < b.size(); ++var) {
    if (b.size() - at < 8) return Str("the file ends inside the tag of variable ", var);
    const uint32_t type = u32(b.data() + at), n = u32(b.data() + at + 4);
    if (type >> 16) {  // small data element: tag and data in 8 bytes
      at += 8;
      continue;
    }
    if (n > b.size() - at - 8)
      return Str("variable ", var, " declares ", n, " bytes but the file holds ", b.size() - at - 8, " more");
    if (type == 15) {  // miCOMPRESSED
      z_stream z{};
      if (inflateInit(&z) != Z_OK) return Str("variable ", var, ": zlib cannot start");
      z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(b.data() + at + 8));
      z.avail_in = n;
      unsigned char buf[16384];
      int rc = Z_OK;
      uint64_t out = 0;
      while (rc == Z_OK && out <= kMaxRecordBytes * 16) {
        z.next_out = buf;
        z.avail_out = sizeof buf;
        rc = inflate(&z, Z_NO_FLUSH);
        out += sizeof buf - z.avail_out;
        if (rc == Z_BUF_ERROR && z.avail_in == 0) break;  // input ended before the stream did
      }
      inflateEnd(&z);
      if (rc != Z_STREAM_END)
        return Str("variable ", var, ": its compressed data ", rc == Z_DATA_ERROR ? "is corrupt" : "ends early");
      at += 8 + n;
    } else {
      at += 8 + ((n + 7) & ~size_t{7});  // uncompressed elements are padded to 8 bytes
    }
  }
  return std::nullopt;
}

}  // namespace

Pascal3dRecord ReadPascal3dRecord(const fs::path& path, const Pascal3dOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw InputError(why);
  QuietMatio();
  const Ctx ctx{path.string()};
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError(Str(path.string(), ": file not found"));
  const uintmax_t bytes = fs::file_size(path, ec);
  if (!ec && bytes > kMaxRecordBytes)
    throw InputError(Str(path.string(), ": ", bytes, " bytes is too large for a Pascal3D+ record"));
  if (const auto damage = Mat5Damage(ReadFile(path)))
    throw InputError(Str(path.string(), ": truncated or corrupt MAT file (", *damage, ")"));
  std::unique_ptr<mat_t, MatCloser> mat(Mat_Open(path.c_str(), MAT_ACC_RDONLY));
  if (!mat) throw InputError(Str(path.string(), ": not a MATLAB .mat file matio can read"));
  std::unique_ptr<matvar_t, VarFreer> record(Mat_VarRead(mat.get(), "record"));
  if (!record) {
    if (ListsVariable(path, "record"))
      throw InputError(Str(path.string(), ": variable 'record' cannot be read (truncated or corrupt file)"));
    throw InputError(Str(path.string(), ": no variable 'record'"));
  }
  if (record->class_type != MAT_C_STRUCT || NumElements(record.get()) != 1)
    throw InputError(Str(path.string(), ": 'record' is not a 1x1 struct"));
  matvar_t* r = record.get();

  Pascal3dRecord rec;
  rec.id = path.stem().string();
  const auto filename = ctx.OptText(r, "filename", 0, "record");
  if (!filename || filename->empty()) ctx.Fail("record", "field 'filename' is missing or empty");
  rec.filename = *filename;
  if (matvar_t* size = Field(r, "size")) {
    if (size->class_type != MAT_C_STRUCT) ctx.Fail("record", "field 'size' is not a struct");
    rec.width = static_cast<int>(ctx.Scalar(size, "width", 0, "record.size"));
    rec.height = static_cast<int>(ctx.Scalar(size, "height", 0, "record.size"));
    rec.depth = static_cast<int>(ctx.OptScalar(size, "depth", 0, "record.size").value_or(3));
  } else if (matvar_t* imgsize = Field(r, "imgsize")) {
    const auto v = AsNumbers(imgsize);
    if (!v || v->size() < 2) ctx.Fail("record", "field 'imgsize' is not [width height depth]");
    for (double x : *v)
      if (!std::isfinite(x) || std::abs(x) > 1e9) ctx.Fail("record", "field 'imgsize' is not finite");
    rec.width = static_cast<int>((*v)[0]);
    rec.height = static_cast<int>((*v)[1]);
    if (v->size() >= 3) rec.depth = static_cast<int>((*v)[2]);
  } else {
    ctx.Fail("record", "neither 'size' nor 'imgsize' is present");
  }
  if (rec.width <= 0 || rec.height <= 0)
    ctx.Fail("record", Str("image size ", rec.width, "x", rec.height, " is not positive"));
  rec.segmented = ctx.Flag(r, "segmented", 0, "record");

  matvar_t* objects = Field(r, "objects");
  if (objects && objects->class_type != MAT_C_STRUCT)
    ctx.Fail("record", "field 'objects' is not a struct array");
  const size_t n = NumElements(objects);
  for (size_t k = 0; k < n; ++k) {
    const std::string where = Str("record.objects(", k + 1, ")");
    Pascal3dObject o;
    const auto cls = ctx.OptText(objects, "class", k, where);
    if (!cls || cls->empty()) ctx.Fail(where, "field 'class' is missing or empty");
    o.cls = *cls;
    o.view = ctx.OptText(objects, "view", k, where).value_or("Unspecified");
    if (o.view.empty()) o.view = "Unspecified";
    o.truncated = ctx.Flag(objects, "truncated", k, where);
    o.occluded = ctx.Flag(objects, "occluded", k, where);
    o.difficult = ctx.Flag(objects, "difficult", k, where);
    matvar_t* bbox_var = Field(objects, "bbox", k);
    if (!bbox_var) ctx.Fail(where, "field 'bbox' is missing or empty");
    const auto bbox = AsNumbers(bbox_var);
    if (!bbox) ctx.Fail(where, "field 'bbox' is not numeric");
    if (bbox->size() != 4) ctx.Fail(where, Str("field 'bbox' has ", bbox->size(), " numbers, not 4"));
    for (double x : *bbox)
      if (!std::isfinite(x)) ctx.Fail(where, "field 'bbox' is not finite");
    o.bbox = {(*bbox)[0], (*bbox)[1], (*bbox)[2], (*bbox)[3]};
    const std::string box = Str("bbox [", FormatNumber(o.bbox.xmin), " ", FormatNumber(o.bbox.ymin),
                                " ", FormatNumber(o.bbox.xmax), " ", FormatNumber(o.bbox.ymax), "]");
    if (o.bbox.xmax < o.bbox.xmin || o.bbox.ymax < o.bbox.ymin) ctx.Fail(where, box + " has x2 < x1 or y2 < y1");
    if (options.check_box_bounds &&
        (o.bbox.xmin < 1 || o.bbox.ymin < 1 || o.bbox.xmax > rec.width || o.bbox.ymax > rec.height))
      ctx.Fail(where, Str(box, " leaves the ", rec.width, "x", rec.height, " image"));

    if (matvar_t* vp = Field(objects, "viewpoint", k)) {
      const std::string vw = where + ".viewpoint";
      if (vp->class_type != MAT_C_STRUCT || NumElements(vp) != 1)
        ctx.Fail(where, "field 'viewpoint' is not a 1x1 struct");
      Pascal3dViewpoint p;
      p.distance = ctx.Scalar(vp, "distance", 0, vw);
      // distance 0: not annotated (project_3d.m skips it); its other fields may be absent.
      const bool annotated = p.distance != 0;
      auto get = [&](const char* name, double fallback, bool required) {
        if (annotated && required) return ctx.Scalar(vp, name, 0, vw);
        return ctx.OptScalar(vp, name, 0, vw).value_or(fallback);
      };
      p.azimuth = get("azimuth", 0, true);
      p.elevation = get("elevation", 0, true);
      p.px = get("px", 0, true);
      p.py = get("py", 0, true);
      p.focal = get("focal", 1, false);
      p.theta = get("theta", 0, false);
      p.viewport = get("viewport", options.default_viewport, false);
      if (p.distance < 0) ctx.Fail(vw, Str("distance ", FormatNumber(p.distance), " is negative"));
      if (annotated) {
        if (!(p.focal > 0)) ctx.Fail(vw, Str("focal ", FormatNumber(p.focal), " is not > 0"));
        if (!(p.viewport > 0)) ctx.Fail(vw, Str("viewport ", FormatNumber(p.viewport), " is not > 0"));
        if (std::abs(p.elevation) > 90)
          ctx.Fail(vw, Str("elevation ", FormatNumber(p.elevation), " is outside [-90, 90]"));
      }
      o.viewpoint = p;
    }
    o.cad_index = ctx.OptScalar(objects, "cad_index", k, where);
    if (const auto model = ctx.OptText(objects, "shape", k, where)) {
      ShapeRef s;
      s.model = *model;
      if (matvar_t* st = Field(objects, "stretch", k)) {
        const auto v = AsNumbers(st);
        if (!v || v->size() != 3) ctx.Fail(where, "field 'stretch' is not 3 numbers");
        for (int i = 0; i < 3; ++i) {
          if (!std::isfinite((*v)[i]) || !((*v)[i] > 0)) ctx.Fail(where, "field 'stretch' is not 3 positive numbers");
          s.stretch[i] = (*v)[i];
        }
      }
      o.shape = s;
    }
    rec.objects.push_back(std::move(o));
  }
  return rec;
}

ImageRecord Pascal3dToImageRecord(const Pascal3dRecord& record, const Pascal3dOptions& options,
                                  int* not_annotated) {
  ImageRecord rec;
  rec.id = record.id;
  rec.filename = record.filename;
  rec.width = record.width;
  rec.height = record.height;
  rec.depth = record.depth;
  rec.segmented = record.segmented;
  for (const Pascal3dObject& p : record.objects) {
    Object o;
    o.name = p.cls;
    o.pose = p.view;
    o.truncated = p.truncated;
    o.occluded = p.occluded;
    o.difficult = p.difficult;
    o.box = p.bbox;
    if (p.viewpoint) {
      if (p.viewpoint->distance > 0)
        o.viewpoint = Pascal3dToView(*p.viewpoint, record.width, record.height, options);
      else if (not_annotated)
        ++*not_annotated;
    }
    if (p.shape) {
      o.shape = p.shape;
    } else if (p.cad_index) {
      ShapeRef s;
      s.model = Str("pascal3d:", p.cls, "/", FormatNumber(*p.cad_index));
      o.shape = s;
    }
    rec.objects.push_back(std::move(o));
  }
  return rec;
}

ImageRecord ReadPascal3dAnnotation(const fs::path& path, const Pascal3dOptions& options) {
  return Pascal3dToImageRecord(ReadPascal3dRecord(path, options), options);
}

Pascal3dRecord Pascal3dFromImageRecord(const ImageRecord& image, const std::string& cls,
                                       const Pascal3dOptions& options) {
  Pascal3dRecord r;
  r.id = image.id;
  r.filename = image.filename;
  r.width = image.width;
  r.height = image.height;
  r.depth = image.depth;
  r.segmented = image.segmented;
  const std::string prefix = Str("pascal3d:", cls, "/");
  for (const Object& o : image.objects) {
    Pascal3dObject p;
    p.cls = o.name;
    p.view = o.pose.empty() ? "Unspecified" : o.pose;
    p.bbox = o.box;
    p.truncated = o.truncated;
    p.occluded = o.occluded;
    p.difficult = o.difficult;
    // An object of the folder's class always has a viewpoint (the loader requires one): distance
    // 0, Pascal3D+'s "not annotated", when the object has none (a plain VOC photo copied into an
    // augmented set, another instance of a synthesized image).
    if (o.name == cls)
      p.viewpoint = o.viewpoint ? ViewToPascal3d(*o.viewpoint, image.width, image.height, options) : Pascal3dViewpoint{};
    if (o.shape) {
      const std::string& m = o.shape->model;
      const auto n = m.rfind(prefix, 0) == 0 ? ParseFiniteNumber(m.substr(prefix.size())) : std::nullopt;
      if (n && o.name == cls) p.cad_index = *n;
      p.shape = o.shape;
    }
    r.objects.push_back(std::move(p));
  }
  return r;
}

namespace {

// Owned matvar_t trees built for writing. Mat_VarSetStructFieldByName hands ownership of the
// field to the struct, so only the top-level variable is freed.
// UTF-8, not UINT8: matio 1.5.23 writes a compressed struct holding a UINT8 char field so that
// every later field reads back empty.
matvar_t* MatText(const std::string& s) {
  size_t dims[2] = {1, s.size()};
  return Mat_VarCreate(nullptr, MAT_C_CHAR, MAT_T_UTF8, 2, dims, const_cast<char*>(s.data()), 0);
}
matvar_t* MatNumbers(std::vector<double> v) {
  size_t dims[2] = {1, v.size()};
  return Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, v.data(), 0);
}
matvar_t* MatEmpty() {
  size_t dims[2] = {0, 0};
  return Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, nullptr, 0);
}
matvar_t* MatStruct(const char* name, size_t n, const std::vector<const char*>& fields) {
  std::vector<const char*> names = fields;
  names.push_back(nullptr);  // matio's field list ends with a null pointer
  size_t dims[2] = {1, n};
  return Mat_VarCreateStruct2(name, 2, dims, names.data());
}
void Set(matvar_t* s, const char* field, size_t index, matvar_t* value) {
  VA_CHECK(value != nullptr, "matio could not create field ", field);
  // Returns the previous value (none here: every field is set once).
  matvar_t* old = Mat_VarSetStructFieldByName(s, field, index, value);
  if (old) Mat_VarFree(old);
}

}  // namespace

void WritePascal3dRecord(const fs::path& path, const Pascal3dRecord& record) {
  QuietMatio();
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  static std::atomic<int> counter{0};
  const fs::path tmp = path.string() + Str(".tmp-", ::getpid(), "-", counter++);
  // Mat_CreateVer's header text replaces matio's default, which holds the date and the host.
  std::unique_ptr<mat_t, MatCloser> mat(
      Mat_CreateVer(tmp.c_str(), "MATLAB 5.0 MAT-file, written by viewaug (Pascal3D+ record)", MAT_FT_MAT5));
  if (!mat) throw InputError(Str(path.string(), ": cannot create the file (", tmp.string(), ")"));

  const std::vector<const char*> ofields = {"class", "view", "bbox", "viewpoint", "truncated", "occluded",
                                            "difficult", "cad_index", "shape", "stretch"};
  matvar_t* objects = MatStruct(nullptr, record.objects.size(), ofields);
  for (size_t k = 0; k < record.objects.size(); ++k) {
    const Pascal3dObject& o = record.objects[k];
    Set(objects, "class", k, MatText(o.cls));
    Set(objects, "view", k, MatText(o.view));
    Set(objects, "bbox", k, MatNumbers({o.bbox.xmin, o.bbox.ymin, o.bbox.xmax, o.bbox.ymax}));
    if (o.viewpoint) {
      const Pascal3dViewpoint& p = *o.viewpoint;
      matvar_t* vp = MatStruct(nullptr, 1, {"azimuth", "elevation", "distance", "focal", "px", "py",
                                            "theta", "viewport"});
      Set(vp, "azimuth", 0, MatNumbers({p.azimuth}));
      Set(vp, "elevation", 0, MatNumbers({p.elevation}));
      Set(vp, "distance", 0, MatNumbers({p.distance}));
      Set(vp, "focal", 0, MatNumbers({p.focal}));
      Set(vp, "px", 0, MatNumbers({p.px}));
      Set(vp, "py", 0, MatNumbers({p.py}));
      Set(vp, "theta", 0, MatNumbers({p.theta}));
      Set(vp, "viewport", 0, MatNumbers({p.viewport}));
      Set(objects, "viewpoint", k, vp);
    } else {
      Set(objects, "viewpoint", k, MatEmpty());
    }
    Set(objects, "truncated", k, MatNumbers({o.truncated ? 1.0 : 0.0}));
    Set(objects, "occluded", k, MatNumbers({o.occluded ? 1.0 : 0.0}));
    Set(objects, "difficult", k, MatNumbers({o.difficult ? 1.0 : 0.0}));
    Set(objects, "cad_index", k, o.cad_index ? MatNumbers({*o.cad_index}) : MatEmpty());
    if (o.shape) {
      Set(objects, "shape", k, MatText(o.shape->model));
      const Eigen::Vector3d& s = o.shape->stretch;
      Set(objects, "stretch", k, MatNumbers({s.x(), s.y(), s.z()}));
    } else {
      Set(objects, "shape", k, MatEmpty());
      Set(objects, "stretch", k, MatEmpty());
    }
  }
  matvar_t* size = MatStruct(nullptr, 1, {"width", "height", "depth"});
  Set(size, "width", 0, MatNumbers({double(record.width)}));
  Set(size, "height", 0, MatNumbers({double(record.height)}));
  Set(size, "depth", 0, MatNumbers({double(record.depth)}));
  std::unique_ptr<matvar_t, VarFreer> rec(
      MatStruct("record", 1, {"filename", "size", "segmented", "objects"}));
  Set(rec.get(), "filename", 0, MatText(record.filename));
  Set(rec.get(), "size", 0, size);
  Set(rec.get(), "segmented", 0, MatNumbers({record.segmented ? 1.0 : 0.0}));
  Set(rec.get(), "objects", 0, objects);
  const int status = Mat_VarWrite(mat.get(), rec.get(), MAT_COMPRESSION_ZLIB);
  mat.reset();  // closes (flushes) the file
  if (status != 0) {
    fs::remove(tmp, ec);
    throw InputError(Str(path.string(), ": cannot write the record (disk full or not writable?)"));
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw InputError(Str(path.string(), ": cannot write (", ec.message(), ")"));
  }
}

std::vector<std::string> Pascal3dClassFolders(const fs::path& annotations) {
  static const std::string suffix = "_pascal";
  std::vector<std::string> classes;
  std::error_code ec;
  if (!fs::is_directory(annotations, ec)) return classes;
  for (const auto& e : fs::directory_iterator(annotations)) {
    const std::string n = e.path().filename().string();
    if (e.is_directory(ec) && n.size() > suffix.size() && n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0)
      classes.push_back(n.substr(0, n.size() - suffix.size()));
  }
  std::sort(classes.begin(), classes.end());
  return classes;
}

void WritePascal3dRecords(const fs::path& root, const std::vector<ImageRecord>& records,
                          const std::vector<std::string>& classes, const Pascal3dOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw InputError(why);
  struct Item {
    const ImageRecord* image;
    const std::string* cls;
  };
  std::vector<Item> items;
  for (const std::string& cls : classes)
    for (const ImageRecord& r : records) {
      bool has = false;
      for (const Object& o : r.objects) has |= o.name == cls;
      if (has) items.push_back({&r, &cls});
    }
  // Each item its own file: the bytes cannot depend on the order or the thread count.
  ParallelFor(0, static_cast<int64_t>(items.size()), [&](int64_t i) {
    const Item& it = items[i];
    const fs::path file = root / "Annotations" / (*it.cls + "_pascal") / (it.image->id + ".mat");
    WritePascal3dRecord(file, Pascal3dFromImageRecord(*it.image, *it.cls, options));
  });
}

}  // namespace viewaug
