// One entry point that loads an image set of any manifest dataset as a VocDataset, whatever
// its format: "voc" and "generated" (a VOC-layout folder) through LoadVocDataset, "pascal3d"
// as the VOC set with the Pascal3D+ records' viewpoints and CAD models attached.
//
// Pascal3D+ (format "pascal3d"): images, boxes and flags come from the VOC root
// (DatasetSpec::root); for every class folder PASCAL3D/Annotations/<cls>_pascal/ and every image
// of the set with a record <id>.mat there, the record's objects of class <cls> are matched to
// the image's VOC objects of that class by box (VOC IoU >= min_box_overlap, one to one, best
// overlap first). Then, for every VOC object of a class that has a folder:
//   viewpoint = its matched record object's (Pascal3dToView), or none (unmatched, or the
//               record's distance is 0: not annotated);
//   shape     = the record's `shape` field (records viewaug wrote), else the CAD model of
//               cad_index N when PASCAL3D/CAD/<cls>/NN.off exists (NN two digits, as the
//               release ships them), else the VOC XML's <shape> (kept), else none.
// Record objects that match no VOC object are reported, never guessed (DatasetLoadReport and
// one warning line). Images of the set without a record keep no viewpoint for those classes.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "datasets_manifest/dataset_spec.h"
#include "datasets_manifest/pascal3d.h"
#include "datasets_manifest/voc.h"

namespace viewaug {

struct DatasetLoadOptions {
  VocLoadOptions voc;
  Pascal3dOptions pascal3d;
  // Pascal3D+ class folders to read (<cls>_pascal). Empty (default): every "<x>_pascal" folder
  // of PASCAL3D/Annotations/. A listed class without its folder is an error.
  std::vector<std::string> classes;
  // Smallest VOC box overlap of a record object and the VOC object it annotates. Default 0.7
  // (Pascal3D+'s boxes are VOC's own, so matches have overlap 1; 0.7 tolerates a re-rounded box).
  double min_box_overlap = 0.7;
  // Log one warning line when record objects are left unmatched. Default true.
  bool warn_unmatched = true;
  bool Check(std::string* why) const;
};

struct DatasetLoadReport {
  int records = 0;          // .mat files read
  int matched = 0;          // record objects (of their folder's class) matched to a VOC object
  int viewpoints = 0;       // of those, with a viewpoint (the others have distance 0)
  int not_annotated = 0;    // matched objects whose viewpoint has distance 0 (skipped)
  int cad_models = 0;       // matched objects given a PASCAL3D/CAD/<cls>/NN.off model
  int voc_without_record = 0;  // VOC objects of a folder's class with no matched record object
  // One line per record object that matches no VOC object:
  // "FILE: record.objects(2) (car, bbox [1 2 30 40]) matches no VOC object of image ID".
  std::vector<std::string> unmatched;
};

// Loads image set `set` of dataset `d` (see above). Throws InputError naming the file and the
// field: everything LoadVocDataset throws, a record ReadPascal3dRecord rejects, a missing
// class folder ("DIR: no Pascal3D+ class folder for class 'car' (dataset 'voc07')"), a record
// object of its folder's class without a `viewpoint`, a record whose image size differs from
// the VOC annotation's. The result does not depend on the thread count.
VocDataset LoadDataset(const DatasetSpec& d, const std::string& set,
                       const DatasetLoadOptions& options = {}, DatasetLoadReport* report = nullptr);

// The CAD model file of Pascal3D+ cad_index `index` of class `cls`:
// PASCAL3D/CAD/<cls>/<NN>.off (01.off for index 1).
fs::path Pascal3dCadPath(const fs::path& pascal3d_root, const std::string& cls, int index);

// Image ids name files and images across the datasets one job reads together (the augment
// output's JPEGImages/<id>.jpg and Annotations/<id>.xml, the experiment's test images), so two
// datasets may not share one. Records dataset `dataset`'s image `id` in *owners (id -> dataset)
// and throws InputError naming both datasets when another one holds it already; `what` says
// which sets, e.g. "sets.augment". The same dataset may claim an id again (an image in two of
// its sets).
void ClaimImageId(std::map<std::string, std::string>* owners, const std::string& id, const std::string& dataset,
                  const std::string& what);

}  // namespace viewaug
