// The manifest reader's building blocks (internal to viewaug_manifest: manifest.cc reads the
// sections with them): a JSON-pointer-tracking reader that collects every problem instead of
// stopping at the first, and the resolution of paths and globs against the manifest's folder.
#pragma once

#include <cstddef>
#include <filesystem>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/options.h"

namespace viewaug::manifest_reader {

using nlohmann::json;

// JSON pointer escaping of one key ("~" -> "~0", "/" -> "~1").
std::string Escape(const std::string& key);
// "a string", "an object", ... for messages.
std::string TypeName(const json& j);
// The value as it appears in the file, shortened for messages.
std::string Shown(const json& j);
// Levenshtein distance (suggestions for unknown keys).
size_t EditDistance(const std::string& a, const std::string& b);

struct Ctx {
  std::string file;  // as shown in messages
  fs::path dir;      // relative paths resolve here
  bool check_files = true;
  std::vector<std::string>* problems;
  void Error(const std::string& ptr, const std::string& msg) const {
    problems->push_back(Str(file, ":", ptr.empty() ? "/" : ptr, ": ", msg));
  }
};

class Obj {
 public:
  // j == nullptr: the section is absent; every getter leaves its default.
  Obj(const Ctx& ctx, const json* j, std::string ptr) : ctx_(ctx), j_(j), ptr_(std::move(ptr)) {
    if (j_ && !j_->is_object()) {
      ctx_.Error(ptr_, Str("expected an object, got ", TypeName(*j_)));
      j_ = nullptr;
    }
  }
  ~Obj() { ReportUnknown(); }
  Obj(const Obj&) = delete;

  const std::string& ptr() const { return ptr_; }
  bool present() const { return j_ != nullptr; }
  std::string Ptr(const std::string& key) const { return ptr_ + "/" + Escape(key); }

  // The raw value of `key` (marks it known), or nullptr.
  const json* Get(const std::string& key, bool required = false) {
    known_.insert(key);
    if (!j_) return nullptr;
    auto it = j_->find(key);
    if (it == j_->end()) {
      if (required) ctx_.Error(Ptr(key), "required key is missing");
      return nullptr;
    }
    return &*it;
  }

  bool Int(const std::string& key, int* out, bool required = false) {
    const json* v = Get(key, required);
    return v && ParseInt(*v, Ptr(key), out);
  }
  bool Uint64(const std::string& key, uint64_t* out) {
    const json* v = Get(key);
    if (!v) return false;
    if (v->is_number_unsigned() || (v->is_number_integer() && v->get<int64_t>() >= 0)) {
      *out = v->get<uint64_t>();
      return true;
    }
    Expect(*v, Ptr(key), "a non-negative integer");
    return false;
  }
  bool Double(const std::string& key, double* out, bool required = false) {
    const json* v = Get(key, required);
    return v && ParseDouble(*v, Ptr(key), out);
  }
  bool Bool(const std::string& key, bool* out) {
    const json* v = Get(key);
    if (!v) return false;
    if (!v->is_boolean()) return Expect(*v, Ptr(key), "true or false");
    *out = v->get<bool>();
    return true;
  }
  bool String(const std::string& key, std::string* out, bool required = false) {
    const json* v = Get(key, required);
    if (!v) return false;
    if (!v->is_string()) return Expect(*v, Ptr(key), "a string");
    *out = v->get<std::string>();
    return true;
  }
  // An enumerated option, by name (core/options.h: EnumNames<E>).
  template <typename E>
  bool Enum(const std::string& key, E* out) {
    std::string name;
    if (!String(key, &name)) return false;
    if (ParseEnum(name, out)) return true;
    ctx_.Error(Ptr(key), NotOneOf<E>(name));
    return false;
  }
  bool StringList(const std::string& key, std::vector<std::string>* out, bool required = false) {
    const json* v = Get(key, required);
    if (!v) return false;
    if (!v->is_array()) return Expect(*v, Ptr(key), "an array of strings");
    std::vector<std::string> r;
    bool ok = true;
    for (size_t i = 0; i < v->size(); ++i) {
      const json& e = (*v)[i];
      if (!e.is_string()) {
        ok = Expect(e, Str(Ptr(key), "/", i), "a string");
        continue;
      }
      r.push_back(e.get<std::string>());
    }
    if (ok) *out = std::move(r);
    return ok;
  }
  bool IntList(const std::string& key, std::vector<int>* out) {
    const json* v = Get(key);
    if (!v) return false;
    if (!v->is_array()) return Expect(*v, Ptr(key), "an array of integers");
    std::vector<int> r(v->size());
    bool ok = true;
    for (size_t i = 0; i < v->size(); ++i) ok = ParseInt((*v)[i], Str(Ptr(key), "/", i), &r[i]) && ok;
    if (ok) *out = std::move(r);
    return ok;
  }
  bool RangeValue(const std::string& key, Range* out) {
    const json* v = Get(key);
    return v && ParseRange(*v, Ptr(key), out);
  }
  bool ParseRange(const json& v, const std::string& p, Range* out) {
    if (!v.is_array() || v.size() != 2) return Expect(v, p, "an array of two numbers [low, high]");
    Range r;
    const bool ok = ParseDouble(v[0], p + "/0", &r[0]) & ParseDouble(v[1], p + "/1", &r[1]);
    if (ok) *out = r;
    return ok;
  }

  const Ctx& ctx() const { return ctx_; }

 private:
  bool Expect(const json& v, const std::string& p, const std::string& what) {
    ctx_.Error(p, Str("expected ", what, ", got ", TypeName(v), " (", Shown(v), ")"));
    return false;
  }
  bool ParseInt(const json& v, const std::string& p, int* out) {
    if (v.is_number_integer()) {
      const int64_t x = v.get<int64_t>();
      if (x < std::numeric_limits<int>::min() || x > std::numeric_limits<int>::max()) {
        ctx_.Error(p, Str(x, " is out of the integer range"));
        return false;
      }
      *out = static_cast<int>(x);
      return true;
    }
    if (v.is_number_unsigned()) {
      ctx_.Error(p, Str(Shown(v), " is out of the integer range"));
      return false;
    }
    return Expect(v, p, "an integer");
  }
  bool ParseDouble(const json& v, const std::string& p, double* out) {
    if (!v.is_number()) return Expect(v, p, "a number");
    *out = v.get<double>();
    return true;
  }
  void ReportUnknown() {
    if (!j_) return;
    for (auto it = j_->begin(); it != j_->end(); ++it) {
      if (known_.count(it.key())) continue;
      std::string best;
      size_t best_d = 3;  // suggest only close matches
      for (const auto& k : known_) {
        const size_t d = EditDistance(it.key(), k);
        if (d < best_d) best_d = d, best = k;
      }
      ctx_.Error(Ptr(it.key()), best.empty() ? std::string("unknown key")
                                             : Str("unknown key (did you mean \"", best, "\"?)"));
    }
  }

  const Ctx& ctx_;
  const json* j_;
  std::string ptr_;
  std::set<std::string> known_;
};

// Adds the OptionErrors of a struct, prefixed with the section's pointer.
template <typename T>
void Report(const Ctx& ctx, const std::string& ptr, const T& options) {
  for (const auto& e : options.Errors()) ctx.Error(ptr + "/" + e.field, e.message);
}

// A path of the manifest, resolved against its folder when relative.
fs::path Resolve(const Ctx& ctx, const std::string& p);
bool HasGlob(const std::string& s);
// The files matching a glob, sorted.
std::vector<std::string> ExpandGlob(const fs::path& pattern);
// Resolves one file or glob (at pointer `ptr`) into `out`; reports a missing file or an empty glob.
void ResolveOne(const Ctx& ctx, const std::string& ptr, const std::string& spec, const char* what,
                std::vector<std::string>* out);
std::vector<std::string> ResolveFiles(const Ctx& ctx, const std::string& ptr,
                                      const std::vector<std::string>& specs, const char* what);
// Checks "sh3d:CATALOG/FOLDER" and keeps it as written, or resolves a mesh path / glob.
void ResolveModels(const Ctx& ctx, const std::string& ptr, const std::vector<std::string>& specs,
                   const fs::path& sh3d_root, std::vector<std::string>* out);
// Line and column (1-based) of a byte offset.
std::pair<size_t, size_t> LineColumn(const std::string& text, size_t byte);

}  // namespace viewaug::manifest_reader
