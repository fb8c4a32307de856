// The fuzzed entry points, shared by the libFuzzer targets (fuzz/<target>_fuzz.cc) and the
// regression test that replays every kept crasher (tests/hardening/fuzz_regression_test.cc).
// Each function feeds one input to a parser. Bad input must surface as InputError (caught
// here); anything else escaping - another exception, a failed VA_CHECK, a sanitizer report - is
// a bug. Parsers that read files by path get the bytes through a per-process scratch folder.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>


#include <nlohmann/json.hpp>

#include "core/error.h"

namespace viewaug::fuzz {

// A folder private to this process, reused by every input.
inline const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("viewaug_fuzz_" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

// Writes `bytes` to ScratchDir()/name and returns the path.
inline std::filesystem::path WriteScratch(const std::string& name, const std::string& bytes) {
  const auto p = ScratchDir() / name;
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return p;
}

inline std::string AsString(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

}  // namespace viewaug::fuzz

// The harnesses are defined by the files that include this header after defining one of
// VIEWAUG_FUZZ_{MANIFEST,VOC,MESH,EXR,DPM,COMP3} (each needs its own libraries), or all of them.
#if defined(VIEWAUG_FUZZ_ALL) || defined(VIEWAUG_FUZZ_MANIFEST)
#include "datasets_manifest/manifest.h"
namespace viewaug::fuzz {
// The manifest loader, file checks off (the input's paths point nowhere); a valid manifest
// must also convert back to JSON.
inline void Manifest(const std::string& bytes) {
  const auto path = WriteScratch("m.json", bytes);
  viewaug::Manifest m;
  ManifestLoadOptions o;
  o.check_files = false;
  try {
    if (ValidateManifest(path, &m, o).empty()) (void)ManifestToJson(m).dump();
  } catch (const InputError&) {
  }
}
}  // namespace viewaug::fuzz
#endif

#if defined(VIEWAUG_FUZZ_ALL) || defined(VIEWAUG_FUZZ_VOC)
#include "datasets_manifest/voc.h"
namespace viewaug::fuzz {
// The first byte picks the reader: annotation (bounds checked, then written back), annotation
// without bounds checks, image-set file, class image-set file. The rest is the file.
inline void Voc(const std::string& bytes) {
  if (bytes.empty()) return;
  const std::string text = bytes.substr(1);
  try {
    switch (static_cast<uint8_t>(bytes[0]) % 4) {
      case 0:
        (void)VocAnnotationXml(ParseVocAnnotation(text, "fuzz.xml", "fuzz"));
        break;
      case 1:
        (void)ParseVocAnnotation(text, "fuzz.xml", "fuzz", {.check_box_bounds = false});
        break;
      case 2:
        (void)ReadImageSetFile(WriteScratch("set.txt", text));
        break;
      default:
        (void)ReadClassImageSetFile(WriteScratch("car_set.txt", text));
        break;
    }
  } catch (const InputError&) {
  }
}
}  // namespace viewaug::fuzz
#endif

#if defined(VIEWAUG_FUZZ_ALL) || defined(VIEWAUG_FUZZ_VOC)
#include <opencv2/core.hpp>

#include "datasets_manifest/coco_rle.h"
namespace viewaug::fuzz {
// Instance masks. First byte even: the rest is a COCO RLE JSON object (list or compressed
// counts); what parses must decode (when at most 2^22 pixels) and re-encode to the same
// mask. Odd: the rest is an index mask PNG; what reads must write and read back the same.
inline void Rle(const std::string& bytes) {
  if (bytes.empty()) return;
  const std::string rest = bytes.substr(1);
  try {
    if (static_cast<uint8_t>(bytes[0]) % 2 == 0) {
      const nlohmann::json j = nlohmann::json::parse(rest, nullptr, /*allow_exceptions=*/false);
      if (j.is_discarded()) return;
      const CocoRle rle = RleFromJson(j, "fuzz.json");
      if (int64_t(rle.height) * rle.width > (int64_t(1) << 22)) return;
      const cv::Mat m = DecodeRle(rle);
      VA_CHECK(EncodeRle(m).Area() == rle.Area(), "RLE area changes on re-encoding");
      VA_CHECK(m.empty() || cv::countNonZero(DecodeRle(EncodeRle(m)) != m) == 0,
               "RLE round trip differs");
      (void)RleFromJson(RleToJson(rle, true), "compressed");
    } else {
      const cv::Mat m = ReadIndexMask(WriteScratch("mask.png", rest));
      if (m.empty()) return;
      WriteScratch("back.png", EncodeIndexMaskPng(m));
      VA_CHECK(cv::countNonZero(ReadIndexMask(ScratchDir() / "back.png") != m) == 0,
               "index mask PNG round trip differs");
    }
  } catch (const InputError&) {
  }
}
}  // namespace viewaug::fuzz
#endif

#if defined(VIEWAUG_FUZZ_ALL) || defined(VIEWAUG_FUZZ_MESH)
#include "augment/mesh/import.h"
namespace viewaug::fuzz {
// OBJ text, optionally followed by a line "#---mtl---" and the MTL text (written as model.mtl,
// which the seeds' "mtllib model.mtl" loads). Textures are not decoded.
inline void Obj(const std::string& bytes) {
  const std::string sep = "#---mtl---\n";
  const size_t at = bytes.find(sep);
  WriteScratch("model.mtl", at == std::string::npos ? std::string() : bytes.substr(at + sep.size()));
  const auto obj = WriteScratch("model.obj", bytes.substr(0, at));
  try {
    LoadOptions o;
    o.load_textures = false;
    (void)LoadMesh(obj.string(), o);
  } catch (const InputError&) {
  }
}
inline void Off(const std::string& bytes) {
  const auto off = WriteScratch("model.off", bytes);
  try {
    (void)LoadMesh(off.string());
  } catch (const InputError&) {
  }
}
// A Sweet Home 3D catalog (.sh3f zip): list it, then load up to 3 of its models.
inline void Sh3f(const std::string& bytes) {
  WriteScratch("Fuzz.sh3f", bytes);
  const std::string dir = ScratchDir().string();
  try {
    const auto entries = ListCatalog("Fuzz", dir);
    for (size_t i = 0; i < entries.size() && i < 3; ++i) {
      try {
        LoadOptions o;
        o.sh3d_dir = dir;
        o.load_textures = false;
        (void)LoadMesh(entries[i].Spec(), o);
      } catch (const InputError&) {
      }
    }
  } catch (const InputError&) {
  }
}
}  // namespace viewaug::fuzz
#endif

#if defined(VIEWAUG_FUZZ_ALL) || defined(VIEWAUG_FUZZ_EXR)
#include "augment/render/exr.h"
namespace viewaug::fuzz {
// Every EXR reader: channels, RGB (environment maps), G-buffers.
inline void Exr(const std::string& bytes) {
  const std::string path = WriteScratch("in.exr", bytes).string();
  try {
    (void)ReadExrChannels(path);
  } catch (const InputError&) {
  }
  try {
    (void)ReadRgbExr(path);
  } catch (const InputError&) {
  }
  try {
    (void)ReadGBufferExr(path);
  } catch (const InputError&) {
  }
}
}  // namespace viewaug::fuzz
#endif

#if defined(VIEWAUG_FUZZ_ALL) || defined(VIEWAUG_FUZZ_DPM)
#include "detectors/dpm/model.h"
namespace viewaug::fuzz {
// A model that parses must serialize and parse back to the same bytes.
inline void DpmModelFile(const std::string& bytes) {
  try {
    const DpmModel m = ParseDpmModel(bytes, "fuzz.dpm");
    const std::string s = SerializeDpmModel(m);
    VA_CHECK(SerializeDpmModel(ParseDpmModel(s, "roundtrip")) == s, "DPM model round trip differs");
  } catch (const InputError&) {
  }
}
}  // namespace viewaug::fuzz
#endif

#if defined(VIEWAUG_FUZZ_ALL) || defined(VIEWAUG_FUZZ_COMP3)
#include "eval/comp3.h"
namespace viewaug::fuzz {
// What parses must format and parse back to the same text.
inline void Comp3(const std::string& bytes) {
  try {
    const std::string text = eval::FormatComp3(eval::ParseComp3(bytes, "fuzz.txt"));
    VA_CHECK(eval::FormatComp3(eval::ParseComp3(text, "roundtrip")) == text, "comp3 round trip differs");
  } catch (const InputError&) {
  }
}
}  // namespace viewaug::fuzz
#endif

#if defined(VIEWAUG_FUZZ_ALL) || defined(VIEWAUG_FUZZ_PASCAL3D)
#include "datasets_manifest/pascal3d.h"
namespace viewaug::fuzz {
// A Pascal3D+ .mat record (matio): what reads must convert to an ImageRecord, and write and
// read back to the same number of objects.
inline void Pascal3d(const std::string& bytes) {
  const auto path = WriteScratch("record.mat", bytes);
  try {
    const Pascal3dRecord r = ReadPascal3dRecord(path);
    (void)Pascal3dToImageRecord(r);
    const auto again = ScratchDir() / "again.mat";
    WritePascal3dRecord(again, r);
    VA_CHECK(ReadPascal3dRecord(again).objects.size() == r.objects.size(), "pascal3d round trip differs");
  } catch (const InputError&) {
  }
}
}  // namespace viewaug::fuzz
#endif
