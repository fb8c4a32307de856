// Shared plumbing of the hardening tests: running the viewaug CLI as a child process (exit
// status, signal, stderr, peak memory) and writing tiny VOC datasets and manifests.
#pragma once

#include <sys/resource.h>

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "datasets_manifest/dataset.h"
#include "tests/testing/testutil.h"

namespace viewaug::hardening {

namespace fs = std::filesystem;

struct RunOptions {
  double timeout_s = 300;          // the child is SIGKILLed after this (then timed_out = true)
  int64_t file_size_limit = -1;    // RLIMIT_FSIZE of the child in bytes (SIGXFSZ ignored); -1 = none
  double kill_after_s = -1;        // > 0: SIGKILL the child after this many seconds (crash tests)
  // > 0: SIGKILL the child as soon as `kill_watch_dir` holds at least this many regular files
  // (temporaries not counted; polled every 1 ms). A kill point set by progress, not by time,
  // lands at the same stage however loaded the machine is.
  int kill_at_files = -1;
  fs::path kill_watch_dir;
  std::vector<std::string> env;    // extra NAME=VALUE entries
};

struct RunResult {
  bool exited = false;     // returned from main / exit()
  int exit_code = -1;      // when exited
  int signal = 0;          // the signal that ended it, else 0
  bool timed_out = false;
  bool killed_by_us = false;  // kill_after_s fired before the child ended
  double seconds = 0;
  long maxrss_kb = 0;      // wait4 ru_maxrss of the child (KiB on Linux)
  std::string out, err;
  std::string Describe() const;  // "exit 1" / "signal 11", stderr tail, for failure messages
};

// Runs VIEWAUG_BINARY with `args` (stdout/stderr captured through files).
RunResult RunViewaug(const std::vector<std::string>& args, const RunOptions& options = {});

// The last non-empty line of `text` ("" when none).
std::string LastLine(const std::string& text);

// A fresh folder under the system temp dir, removed (recursively) when destroyed.
using testutil::TempDir;

// A deterministic noise image with a red block where `box` (1-based VOC box) is.
cv::Mat TestPhoto(int width, int height, const Box& box, uint64_t seed);

// An image record with one "car" object in `box`, viewed from the annotated viewpoint
// (azimuth 30, elevation 20) so the "annotation" aligner accepts it.
ImageRecord CarRecord(const std::string& id, int width, int height, const Box& box,
                      const std::string& ext = ".jpg");

// Writes ROOT (VOC layout): for each record Annotations/<id>.xml and, when `images` has an
// entry for its id, JPEGImages/<filename> with those bytes (else a TestPhoto JPEG of the
// record's size); ImageSets/Main/<set>.txt and car_<set>.txt.
void WriteTinyVoc(const fs::path& root, const std::string& set, const std::vector<ImageRecord>& records,
                  const std::map<std::string, std::string>& images = {});

// A manifest for `viewaug augment` over ROOT's `set` with the unit cube of tests/data as the car
// model, the "annotation" aligner and cheap synthesis ("projective" at `resolution`, `views`
// views per object). Written to PATH; output.dir = OUT.
void WriteAugmentManifest(const fs::path& path, const fs::path& root, const std::string& set,
                          const fs::path& out, int views = 1, int resolution = 64, int threads = 0);

// Every regular file under `dir` (relative path -> bytes), except those named in `exclude`.
std::map<std::string, std::string> Snapshot(const fs::path& dir,
                                            const std::vector<std::string>& exclude = {"timing.json"});

// Files under `dir` whose name holds ".tmp-" (WriteFileAtomic / EXR temporaries).
std::vector<std::string> TemporaryFiles(const fs::path& dir);

// The number of regular files under `dir` whose name does not hold ".tmp-" (0 when absent).
int CountFinishedFiles(const fs::path& dir);

// Bytes of a PNG of `width` x `height` (any size up to 2^31-1) whose IHDR claims that size, with
// an IDAT of a few bytes: a header that lies about a huge image.
std::string LyingPngHeader(uint32_t width, uint32_t height);

// A zip archive (stored entries, no compression) holding `entries` (name, bytes) in order.
std::string StoredZip(const std::vector<std::pair<std::string, std::string>>& entries);

}  // namespace viewaug::hardening
