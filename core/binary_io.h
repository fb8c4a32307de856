// Binary serialisation for the toolkit's own files (shape-view database, LDA statistics): the
// machine's native layout, little-endian on every supported platform.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <utility>

#include "core/error.h"

namespace viewaug {

class BinaryWriter {
 public:
  template <typename T>
  void Put(const T& v) {
    PutBytes(&v, sizeof(T));
  }
  void PutBytes(const void* p, size_t n) { data_.append(static_cast<const char*>(p), n); }
  void PutDoubles(const double* p, size_t n) { PutBytes(p, n * sizeof(double)); }
  void PutFloats(const float* p, size_t n) { PutBytes(p, n * sizeof(float)); }
  void PutString(const std::string& s) {
    Put<uint32_t>(static_cast<uint32_t>(s.size()));
    data_.append(s);
  }
  const std::string& data() const { return data_; }

 private:
  std::string data_;
};

// Reads from `data` (which must outlive the reader); every read past the end throws
// InputError("PATH: truncated WHAT").
class BinaryReader {
 public:
  BinaryReader(const std::string& data, std::string path, size_t pos = 0, std::string what = "file")
      : data_(data), path_(std::move(path)), what_(std::move(what)), pos_(pos) {}
  template <typename T>
  T Get() {
    T v;
    GetBytes(&v, sizeof(T));
    return v;
  }
  void GetBytes(void* p, size_t n) {
    if (n > data_.size() - pos_) throw InputError(path_ + ": truncated " + what_);
    std::memcpy(p, data_.data() + pos_, n);
    pos_ += n;
  }
  void GetDoubles(double* p, size_t n) { GetBytes(p, n * sizeof(double)); }
  void GetFloats(float* p, size_t n) { GetBytes(p, n * sizeof(float)); }
  std::string GetString() {
    const uint32_t n = Get<uint32_t>();
    if (n > data_.size() - pos_) throw InputError(path_ + ": truncated " + what_);
    std::string s = data_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  bool AtEnd() const { return pos_ == data_.size(); }
  const std::string& path() const { return path_; }

 private:
  const std::string& data_;
  std::string path_, what_;
  size_t pos_;
};

}  // namespace viewaug
