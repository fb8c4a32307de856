// The aligners of the augment job (alignment.source "annotation" and "align") and the
// alignment files they write (align/<image>_<k>.json).
#include <algorithm>
#include <map>
#include <memory>

#include "augment/align/align.h"
#include "augment/align/shapeview_db.h"
#include "augment/pipeline/align_setup.h"
#include "augment/pipeline/augment.h"
#include "augment/pipeline/instances.h"
#include "core/camera_json.h"
#include "core/error.h"
#include "core/io.h"
#include "core/log.h"

namespace viewaug {

using nlohmann::json;

json AlignmentToJson(const ObjectAlignment& a) {
  json parts = json::array();
  for (const auto& p : a.transforms.parts) parts.push_back(Matrix4ToJson(p));
  return {{"shape", a.shape},
          {"camera", CameraToJson(a.camera)},
          {"view", ViewToJson(a.view)},
          {"target", Vec3ToJson(a.target)},
          {"model", Matrix4ToJson(a.transforms.model)},
          {"scale", Vec3ToJson(a.transforms.scale)},
          {"parts", parts},
          {"parts_k", a.parts_k},
          {"details", a.details}};
}

json StoredAlignmentJson(const ObjectAlignment& a) {
  json j = AlignmentToJson(a);
  j["aligner_version"] = kAlignerVersion;
  return j;
}

bool MadeByThisAligner(const json& alignment) {
  const auto v = alignment.find("aligner_version");
  return (v != alignment.end() && v->is_number_integer() ? v->get<int>() : 0) == kAlignerVersion;
}

ObjectAlignment AlignmentFromJson(const json& j, const std::string& source) {
  try {
    ObjectAlignment a;
    a.shape = j.at("shape");
    a.camera = CameraFromJson(j.at("camera"));
    a.view = ViewFromJson(j.at("view"));
    a.target = Vec3FromJson(j.at("target"));
    a.transforms.model = Matrix4FromJson(j.at("model"));
    a.transforms.scale = Vec3FromJson(j.at("scale"));
    for (const auto& p : j.at("parts")) a.transforms.parts.push_back(Matrix4FromJson(p));
    a.parts_k = j.value("parts_k", 0);
    a.details = j.value("details", json::object());
    return a;
  } catch (const std::exception& e) {  // json's, and the readers' invalid_argument
    throw InputError(Str(source, ": not an alignment (", e.what(), ")"));
  }
}

Aligner AnnotationAligner(MeshCache* cache) {
  return [cache](const AlignRequest& req) {
    const cv::Mat& photo = req.photo;
    const ImageRecord& rec = req.record;
    const int k = req.object_index;
    const ClassSpec& cls = req.cls;
    const Object& obj = rec.objects.at(k);
    if (!obj.viewpoint) throw InputError(Str(rec.id, ": object ", k, " has no <viewpoint> (alignment.source is \"annotation\")"));
    ObjectAlignment a;
    std::shared_ptr<const Mesh> mesh;
    if (obj.shape) {
      try {
        mesh = cache->Get(obj.shape->model);
        a.shape = obj.shape->model;
        a.transforms.scale = obj.shape->stretch;
      } catch (const InputError& e) {
        LogWarning(rec.id, ": object ", k, "'s <shape> ", obj.shape->model, " does not load (", e.what(),
                   "); using the class's first model ", cls.models.at(0));
        mesh.reset();
      }
    }
    if (!mesh) {
      a.shape = cls.models.at(0);
      mesh = cache->Get(a.shape);
    }
    BoundingBox bb = mesh->Bounds();
    const Eigen::Vector3d s = a.transforms.scale;
    a.target = Eigen::Vector3d(bb.Center().x() * s.x(), bb.Center().y() * s.y(), bb.Center().z() * s.z());
    a.view = *obj.viewpoint;
    a.camera = CameraFromView(a.view, a.target, photo.cols, photo.rows);
    a.details = {{"source", "annotation"}};
    return a;
  };
}

Aligner PaperAligner(const Manifest& m) {
  const std::string path = AlignDatabasePath(m);
  auto db = std::make_shared<ShapeViewDatabase>(LoadManifestDatabase(m, path));
  auto library = std::make_shared<ShapeLibrary>(db.get());
  const std::string envmap = AlignEnvmap(m);
  // Per class (a request's class is always one of the manifest's): the "alignment" section with
  // the class's own per-object options.
  std::map<std::string, AlignmentOptions> options;
  for (const ClassSpec& c : m.classes) options[c.name] = m.AlignmentFor(c.name);
  const uint64_t seed = m.seed;
  return [db, library, envmap, options, seed](const AlignRequest& req) {
    AlignQuery q;
    q.photo = req.photo;
    const Object& ob = req.record.objects.at(req.object_index);
    q.box = ob.box;
    // Only the visible part is matched: other instances' pixels are not this object's, and a
    // box side on the border of a truncated object is no silhouette edge.
    q.exclude = req.exclude;
    q.mask = req.mask;
    const AlignmentOptions& ao = options.at(req.cls.name);
    if (ao.mask == QueryMaskMethod::kAnnotation && req.mask.empty())
      throw InputError(Str(req.record.id, " object ", req.object_index, ": alignment mask \"annotation\" (class ",
                           req.cls.name, ") needs the dataset's instance masks, SegmentationObject/",
                           req.record.id, ".png, which it lacks"));
    if (ob.truncated) q.truncated = BorderSides(ob.box, req.photo.cols, req.photo.rows);
    q.image_id = req.record.id;
    q.object_index = req.object_index;
    q.class_name = req.cls.name;
    AlignStages stages;
    stages.invert_flip = req.invert_flip;
    const Alignment r = AlignObject(*db, *library, q, ao, seed, stages, envmap, ClassCostOptions(req.cls, ao));
    ObjectAlignment a;
    a.shape = r.shape_spec;
    a.camera = r.camera;
    a.view = r.view;
    a.transforms.scale = r.scale;
    a.transforms.parts = r.parts;
    int shape = -1;
    for (size_t i = 0; i < db->shapes.size(); ++i)
      if (db->shapes[i].spec == r.shape_spec) shape = static_cast<int>(i);
    VA_CHECK(shape >= 0, "aligned shape ", r.shape_spec, " is not in the database");
    a.parts_k = r.parts.empty() ? 0 : std::max(1, db->shapes[shape].parts);
    const BoundingBox bb = library->Get(shape)->Bounds();
    a.target = Eigen::Vector3d(bb.Center().x() * r.scale.x(), bb.Center().y() * r.scale.y(), bb.Center().z() * r.scale.z());
    // Scores only: timings would make the output depend on the machine.
    json stage_scores = json::array();
    for (const auto& st : r.stages) {
      json sj = {{"name", st.name}, {"score", st.score}};
      if (st.name == "flip") sj["alt_score"] = st.alt_score;  // the turned pose's cost: the vote's turnable test
      stage_scores.push_back(sj);
    }
    a.details = {{"source", "align"}, {"stages", stage_scores}};
    if (req.invert_flip) a.details["flip_inverted"] = true;
    return a;
  };
}

}  // namespace viewaug
