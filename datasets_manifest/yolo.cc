#include "datasets_manifest/yolo.h"

#include <map>
#include <set>

#include "core/error.h"
#include "core/io.h"
#include "datasets_manifest/coco.h"
#include "datasets_manifest/dataset_text.h"

namespace viewaug {

bool YoloOptions::Check(std::string* why) const {
  std::set<std::string> seen;
  for (const auto& c : classes) {
    if (c.empty() || !seen.insert(c).second) {
      if (why) *why = Str("YoloOptions.classes: '", c, "' is empty or listed twice");
      return false;
    }
  }
  if (images_dir.empty()) {
    if (why) *why = "YoloOptions.images_dir is empty";
    return false;
  }
  return true;
}

std::string YoloLabels(const ImageRecord& r, const std::vector<std::string>& classes,
                       bool skip_difficult) {
  VA_CHECK(r.width > 0 && r.height > 0, "image ", r.id, " has no size");
  std::map<std::string, int> index;
  for (size_t k = 0; k < classes.size(); ++k) index[classes[k]] = static_cast<int>(k);
  std::string out;
  const double W = r.width, H = r.height;
  for (const Object& o : r.objects) {
    if (o.difficult && skip_difficult) continue;
    const auto it = index.find(o.name);
    if (it == index.end())
      throw InputError(Str("image ", r.id, ": object class '", o.name,
                           "' is not in the YOLO class list"));
    // The +1 convention (see yolo.h): the box spans [xmin - 1, xmax) in continuous x.
    const double cx = (o.box.xmin + o.box.xmax - 1) / (2 * W);
    const double cy = (o.box.ymin + o.box.ymax - 1) / (2 * H);
    out += Str(it->second, " ", FormatNumber(cx), " ", FormatNumber(cy), " ",
               FormatNumber(o.box.Width() / W), " ", FormatNumber(o.box.Height() / H), "\n");
  }
  return out;
}

namespace {
// A YAML double-quoted scalar.
std::string YamlQuote(const std::string& s) {
  std::string q = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') q += '\\';
    q += c;
  }
  return q + "\"";
}
}  // namespace

void WriteYolo(const fs::path& out_dir, const std::vector<ImageRecord>& records,
               const YoloOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw InputError(why);
  const std::vector<std::string> classes =
      options.classes.empty() ? ClassNames(records) : options.classes;
  for (const auto& r : records)
    WriteFileAtomic(out_dir / "labels" / (r.id + ".txt"),
                    YoloLabels(r, classes, options.skip_difficult));
  std::string names, yaml_names;
  for (size_t k = 0; k < classes.size(); ++k) {
    names += classes[k] + "\n";
    yaml_names += Str("  ", k, ": ", YamlQuote(classes[k]), "\n");
  }
  WriteFileAtomic(out_dir / "classes.txt", names);
  WriteFileAtomic(out_dir / "data.yaml",
                  // No "path:" key: YOLO tools then resolve train/val against this file's folder,
                  // and the file does not depend on where the dataset was written (byte-identical
                  // shards, moved datasets).
                  Str("# written by viewaug: YOLO labels in labels/, one file per image\n",
                      "train: ", YamlQuote(options.images_dir), "\n",
                      "val: ", YamlQuote(options.images_dir), "\n",
                      "nc: ", classes.size(), "\n", "names:\n", yaml_names));
}

}  // namespace viewaug
