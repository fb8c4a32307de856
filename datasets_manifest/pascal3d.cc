#include "datasets_manifest/pascal3d.h"

#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include <matio.h>

#include "core/error.h"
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

namespace {

struct MatCloser {
  void operator()(mat_t* m) const { Mat_Close(m); }
};
struct VarFreer {
  void operator()(matvar_t* v) const { Mat_VarFree(v); }
};

size_t NumElements(const matvar_t* v) {
  if (!v || v->rank <= 0 || !v->dims) return 0;
  size_t n = 1;
  for (int i = 0; i < v->rank; ++i) n *= v->dims[i];
  return n;
}

// The field of struct element `index`, or nullptr when the variable is not a struct, has no
// such field, or the field is empty.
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
};

}  // namespace

ImageRecord ReadPascal3dAnnotation(const fs::path& path, const Pascal3dOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw InputError(why);
  const Ctx ctx{path.string()};
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError(Str(path.string(), ": file not found"));
  std::unique_ptr<mat_t, MatCloser> mat(Mat_Open(path.c_str(), MAT_ACC_RDONLY));
  if (!mat) throw InputError(Str(path.string(), ": not a MATLAB .mat file matio can read"));
  std::unique_ptr<matvar_t, VarFreer> record(Mat_VarRead(mat.get(), "record"));
  if (!record) throw InputError(Str(path.string(), ": no variable 'record'"));
  if (record->class_type != MAT_C_STRUCT || NumElements(record.get()) != 1)
    throw InputError(Str(path.string(), ": 'record' is not a 1x1 struct"));
  matvar_t* r = record.get();

  ImageRecord rec;
  rec.id = path.stem().string();
  const auto filename = AsString(Field(r, "filename"));
  if (!filename || filename->empty()) ctx.Fail("record", "field 'filename' is missing or not text");
  rec.filename = *filename;
  if (matvar_t* size = Field(r, "size")) {
    rec.width = static_cast<int>(ctx.Scalar(size, "width", 0, "record.size"));
    rec.height = static_cast<int>(ctx.Scalar(size, "height", 0, "record.size"));
    rec.depth = static_cast<int>(ctx.OptScalar(size, "depth", 0, "record.size").value_or(3));
  } else if (matvar_t* imgsize = Field(r, "imgsize")) {
    const auto v = AsNumbers(imgsize);
    if (!v || v->size() < 2) ctx.Fail("record", "field 'imgsize' is not [width height depth]");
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
    Object o;
    const auto cls = AsString(Field(objects, "class", k));
    if (!cls || cls->empty()) ctx.Fail(where, "field 'class' is missing or not text");
    o.name = *cls;
    o.pose = AsString(Field(objects, "view", k)).value_or("Unspecified");
    if (o.pose.empty()) o.pose = "Unspecified";
    o.truncated = ctx.Flag(objects, "truncated", k, where);
    o.occluded = ctx.Flag(objects, "occluded", k, where);
    o.difficult = ctx.Flag(objects, "difficult", k, where);
    const auto bbox = AsNumbers(Field(objects, "bbox", k));
    if (!bbox) ctx.Fail(where, "field 'bbox' is missing or not numeric");
    if (bbox->size() != 4) ctx.Fail(where, Str("field 'bbox' has ", bbox->size(), " numbers, not 4"));
    for (double x : *bbox)
      if (!std::isfinite(x)) ctx.Fail(where, "field 'bbox' is not finite");
    o.box = {(*bbox)[0], (*bbox)[1], (*bbox)[2], (*bbox)[3]};
    const std::string box = Str("bbox [", FormatNumber(o.box.xmin), " ", FormatNumber(o.box.ymin),
                                " ", FormatNumber(o.box.xmax), " ", FormatNumber(o.box.ymax), "]");
    if (o.box.xmax < o.box.xmin || o.box.ymax < o.box.ymin) ctx.Fail(where, box + " has x2 < x1 or y2 < y1");
    if (options.check_box_bounds &&
        (o.box.xmin < 1 || o.box.ymin < 1 || o.box.xmax > rec.width || o.box.ymax > rec.height))
      ctx.Fail(where, Str(box, " leaves the ", rec.width, "x", rec.height, " image"));

    matvar_t* vp = Field(objects, "viewpoint", k);
    if (vp && vp->class_type == MAT_C_STRUCT) {
      const std::string vw = where + ".viewpoint";
      const auto d = ctx.OptScalar(vp, "distance", 0, vw);
      const auto az = ctx.OptScalar(vp, "azimuth", 0, vw);
      if (d && *d != 0 && az) {
        Pascal3dViewpoint p;
        p.azimuth = *az;
        p.elevation = ctx.Scalar(vp, "elevation", 0, vw);
        p.distance = *d;
        p.focal = ctx.Scalar(vp, "focal", 0, vw);
        p.theta = ctx.OptScalar(vp, "theta", 0, vw).value_or(0.0);
        p.px = ctx.Scalar(vp, "px", 0, vw);
        p.py = ctx.Scalar(vp, "py", 0, vw);
        p.viewport = ctx.OptScalar(vp, "viewport", 0, vw).value_or(options.default_viewport);
        if (p.distance < 0) ctx.Fail(vw, Str("distance ", FormatNumber(p.distance), " is negative"));
        if (!(p.focal > 0)) ctx.Fail(vw, Str("focal ", FormatNumber(p.focal), " is not > 0"));
        if (!(p.viewport > 0)) ctx.Fail(vw, Str("viewport ", FormatNumber(p.viewport), " is not > 0"));
        if (std::abs(p.elevation) > 90)
          ctx.Fail(vw, Str("elevation ", FormatNumber(p.elevation), " is outside [-90, 90]"));
        o.viewpoint = Pascal3dToView(p, rec.width, rec.height, options);
      }
    }
    if (const auto cad = ctx.OptScalar(objects, "cad_index", k, where)) {
      ShapeRef s;
      s.model = Str("pascal3d:", o.name, "/", FormatNumber(*cad));
      o.shape = s;
    }
    rec.objects.push_back(std::move(o));
  }
  return rec;
}

}  // namespace viewaug
