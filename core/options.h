// The options convention every stage follows (COLMAP's): each module declares its own XxxOptions
// struct next to the function it configures, with documented defaults and Errors() / Check();
// the manifest (datasets_manifest/) only maps JSON onto them.
//
// Errors() reports one OptionError per broken rule, naming the field by its manifest key (a JSON
// pointer fragment such as "elevation/1"), so the manifest loader can prefix the file and the
// pointer of the section. Check() is the programmatic form (Ceres' IsValid).
#pragma once

#include <array>
#include <cmath>
#include <initializer_list>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "core/error.h"

namespace viewaug {

struct OptionError {
  std::string field;    // manifest key below the struct's section, e.g. "elevation/1"
  std::string message;  // e.g. "120 is above 90 (degrees)"
};

// Mixin giving Check() to every options struct from its Errors().
template <typename Derived>
struct Checkable {
  // True when no rule is broken; otherwise writes "field: message; ..." to *why.
  bool Check(std::string* why = nullptr) const {
    const auto errors = static_cast<const Derived*>(this)->Errors();
    if (why) {
      why->clear();
      for (const auto& e : errors) *why += (why->empty() ? "" : "; ") + e.field + ": " + e.message;
    }
    return errors.empty();
  }
};

using Range = std::array<double, 2>;  // [lo, hi], inclusive

// Enumerated options: the library holds an enum, the manifest, the CLI and every written file
// its name. A module declares `enum class E` and specialises EnumNames<E> with its table:
//   template <> struct EnumNames<E> { static constexpr std::array<std::pair<E, const char*>, N> kTable{...}; };
template <typename E>
struct EnumNames;

// The name of v ("?" for a value outside the table, which only a cast can make).
template <typename E>
const char* EnumName(E v) {
  for (const auto& [e, n] : EnumNames<E>::kTable)
    if (e == v) return n;
  return "?";
}
// The value named `name`; false (and *v unchanged) when no value has that name.
template <typename E>
bool ParseEnum(const std::string& name, E* v) {
  for (const auto& [e, n] : EnumNames<E>::kTable)
    if (name == n) return *v = e, true;
  return false;
}
// "a, b, c": the names in table order, for messages.
template <typename E>
std::string EnumChoices() {
  std::string list;
  for (const auto& [e, n] : EnumNames<E>::kTable) list += Str(list.empty() ? "" : ", ", n);
  return list;
}
// The message for a name that is not one of E's (the manifest's and the CLI's wording).
template <typename E>
std::string NotOneOf(const std::string& name) {
  return Str("\"", name, "\" is not one of: ", EnumChoices<E>());
}

// Collects rule violations with uniform wording (for the Errors() implementations).
namespace option_rules {

inline std::string Num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// Collects rule violations with uniform wording.
class Rules {
 public:
  explicit Rules(std::vector<OptionError>* out) : out_(out) {}
  void Fail(const std::string& field, const std::string& message) { out_->push_back({field, message}); }
  void AtLeast(const std::string& f, double v, double lo, const char* unit = nullptr) {
    if (!(v >= lo)) Fail(f, Str(Num(v), " is below ", Num(lo), Unit(unit)));
  }
  void Above(const std::string& f, double v, double lo, const char* unit = nullptr) {
    if (!(v > lo)) Fail(f, Str(Num(v), " must be greater than ", Num(lo), Unit(unit)));
  }
  void AtMost(const std::string& f, double v, double hi, const char* unit = nullptr) {
    if (!(v <= hi)) Fail(f, Str(Num(v), " is above ", Num(hi), Unit(unit)));
  }
  void Within(const std::string& f, double v, double lo, double hi, const char* unit = nullptr) {
    if (!std::isfinite(v)) return Fail(f, Str(Num(v), " is not a finite number"));
    AtLeast(f, v, lo, unit);
    AtMost(f, v, hi, unit);
  }
  // A [lo, hi] pair: each end within [min, max], lo <= hi.
  void Interval(const std::string& f, const Range& r, double min, double max, const char* unit) {
    Within(f + "/0", r[0], min, max, unit);
    Within(f + "/1", r[1], min, max, unit);
    if (r[0] > r[1]) Fail(f, Str("lower end ", Num(r[0]), " is above upper end ", Num(r[1])));
  }
  // An enumerated value that is in its table (only a cast can make one that is not).
  template <typename E>
  void Named(const std::string& f, E v) {
    if (std::string(EnumName(v)) == "?") Fail(f, Str("value ", static_cast<int>(v), " is not one of: ", EnumChoices<E>()));
  }
  void OneOf(const std::string& f, const std::string& v, std::initializer_list<const char*> allowed) {
    std::string list;
    for (const char* a : allowed) {
      if (v == a) return;
      list += Str(list.empty() ? "" : ", ", a);
    }
    Fail(f, Str("\"", v, "\" is not one of: ", list));
  }

 private:
  static std::string Unit(const char* u) { return u ? Str(" (", u, ")") : std::string(); }
  std::vector<OptionError>* out_;
};

template <typename T>
void Nested(std::vector<OptionError>* out, const std::string& prefix, const T& sub) {
  for (auto e : sub.Errors()) out->push_back({prefix + "/" + e.field, e.message});
}

}  // namespace option_rules

}  // namespace viewaug
