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

// Writes `data` to `path` atomically: PATH.tmp-PID-N, fsync-free rename. Creates parent
// folders. Throws InputError naming the path and the OS error (read-only folder, full disk).
void WriteFileAtomic(const fs::path& path, const std::string& data);

// Largest image (in pixels) ReadImage accepts; a header claiming more is rejected before decoding.
constexpr int64_t kMaxImagePixels = 100'000'000;

// Reads an 8-bit image (BGR for color = true, else gray). Throws InputError naming the file:
// missing, not an image / corrupt, or too large. Ensures a non-empty Mat.
cv::Mat ReadImage(const fs::path& path, bool color = true);

// Encodes by extension (.png, .jpg, ...) and writes atomically. jpeg_quality for .jpg.
void WriteImage(const fs::path& path, const cv::Mat& image, int jpeg_quality = 95);

}  // namespace viewaug
