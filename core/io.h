// File helpers with user-facing errors and atomic writes (temporary name, then rename), so
// that nothing half-written is ever left under the final name.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace viewaug {

namespace fs = std::filesystem;

// Reads a whole file. Throws InputError("PATH: cannot read (reason)") when it cannot.
std::string ReadFile(const fs::path& path);

// Writes `data` to `path` atomically and durably: writes TemporaryName(path), fsyncs it,
// renames it over `path`, then fsyncs the folder, so that after a crash or a power cut `path`
// is either absent, its old content or all of `data` (never empty or partial, which the resume
// logic would trust). Creates parent folders. Throws InputError naming the path and the OS
// error (read-only folder, full disk, fsync failure).
void WriteFileAtomic(const fs::path& path, const std::string& data);

// The name of a temporary for `path`: "PATH.tmp-HOST-PID-N" (HOST: this machine's host name,
// characters other than [A-Za-z0-9._] replaced by '_'; N: a per-process counter). The host
// name lets RemoveStaleTemporaries tell this node's temporaries from those of other nodes
// writing to the same shared file system.
std::string TemporaryName(const fs::path& path);

// This machine's host name as TemporaryName writes it (sanitised; "unknown-host" when
// gethostname fails).
const std::string& TemporaryHostName();

// Completes an atomic write whose data is in `tmp` (closed): fsyncs `tmp`, renames it to
// `path`, fsyncs `path`'s folder. On failure removes `tmp` and throws InputError naming `path`.
void CommitTemporary(const fs::path& tmp, const fs::path& path);

// Removes, anywhere under `dir`, the temporaries (TemporaryName) that a killed run of *this
// host* left: those whose HOST is this host and whose PID is no longer a live process. Leaves
// every other temporary alone: a live process of this host may be writing it, and on a shared
// file system another node's PID means nothing here (its process may well be alive). Names in
// another form (older "PATH.tmp-PID-N" included) are never touched. Returns the number removed.
// Assumes host names are unique among the nodes sharing `dir` (containers: distinct hostnames).
int RemoveStaleTemporaries(const fs::path& dir);

// Largest image (in pixels) ReadImage accepts; a header claiming more is rejected before decoding.
constexpr int64_t kMaxImagePixels = 100'000'000;

// Largest image file (in bytes) ReadImage accepts: OpenCV decodes from a Mat whose length is an
// int, so a larger file is rejected (before it is read) rather than truncated by a cast.
constexpr int64_t kMaxImageFileBytes = 2147483647;

// Reads an 8-bit image (BGR for color = true, else gray), its pixels as stored (an EXIF
// Orientation tag is ignored, as by the VOC devkit: annotations refer to the stored pixels).
// Throws InputError naming the file:
// missing, not an image / corrupt, or too large (pixels or bytes). Ensures a non-empty Mat.
cv::Mat ReadImage(const fs::path& path, bool color = true);

// Encodes by extension (.png, .jpg, ...) and writes atomically. jpeg_quality for .jpg.
void WriteImage(const fs::path& path, const cv::Mat& image, int jpeg_quality = 95);

}  // namespace viewaug
