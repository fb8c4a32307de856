// Errors, in the three kinds of DESIGN.md:
//  - a bug: VA_CHECK(cond, msg) throws LogicError naming the source line;
//  - bad input: InputError, whose message names the file, the place in it and the problem
//    ("m.json:/views/elevation/1: 120 is above 90 (degrees)");
//  - failures inside parallel work: collected by the caller (see core/parallel.h).
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace viewaug {

// Concatenates its arguments with operator<< (g++ 12 has no <format>).
template <typename... Args>
std::string Str(Args&&... args) {
  std::ostringstream os;
  (os << ... << std::forward<Args>(args));
  return os.str();
}

// Bad input: a file that does not parse, a value out of range, a missing file. The message is
// complete and user-facing; the CLI prints it as one line and exits non-zero.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

// A violated internal invariant (a bug in viewaug, not in the input).
class LogicError : public std::logic_error {
 public:
  explicit LogicError(const std::string& what) : std::logic_error(what) {}
};

}  // namespace viewaug

#define VA_CHECK(cond, ...)                                                              \
  do {                                                                                   \
    if (!(cond))                                                                         \
      throw ::viewaug::LogicError(::viewaug::Str(__FILE__, ":", __LINE__, ": check '",   \
                                                 #cond, "' failed. " __VA_OPT__(, ) __VA_ARGS__)); \
  } while (0)
