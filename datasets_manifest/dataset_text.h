// Number <-> text helpers shared by the dataset readers and writers.
#pragma once

#include <charconv>
#include <cmath>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>

namespace viewaug {

// The shortest decimal text that parses back to exactly `v` (std::to_chars without a
// precision), so that every writer round-trips bit-exactly: 101 -> "101", 96.15 -> "96.15",
// 0.1 + 0.2 -> "0.30000000000000004". -0 is written as "0". Requires a finite v.
inline std::string FormatNumber(double v) {
  if (v == 0) v = 0;  // drop the sign of -0
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

// Strips ASCII whitespace at both ends.
inline std::string_view TrimView(std::string_view s) {
  const char* ws = " \t\r\n\f\v";
  const size_t b = s.find_first_not_of(ws);
  if (b == std::string_view::npos) return {};
  const size_t e = s.find_last_not_of(ws);
  return s.substr(b, e - b + 1);
}

// Parses a whole (trimmed) decimal number; nullopt for empty text, trailing garbage, or a
// value that is not finite (nan, inf), so readers can report those as bad input.
inline std::optional<double> ParseFiniteNumber(std::string_view text) {
  std::string_view s = TrimView(text);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return std::nullopt;
  double v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

}  // namespace viewaug
