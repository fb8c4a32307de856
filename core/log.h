// Minimal leveled logging to stderr. The level is process-wide configuration set by the CLI
// (--verbose / --quiet); library code only reads it.
#pragma once

#include <string>

#include "core/error.h"

namespace viewaug {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3, kSilent = 4 };

void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();
// Writes one line "[viewaug] LEVEL: message" atomically (lines from threads never interleave).
void LogLine(LogLevel level, const std::string& message);

template <typename... Args>
void LogInfo(Args&&... args) {
  if (GetLogLevel() <= LogLevel::kInfo) LogLine(LogLevel::kInfo, Str(std::forward<Args>(args)...));
}
template <typename... Args>
void LogDebug(Args&&... args) {
  if (GetLogLevel() <= LogLevel::kDebug) LogLine(LogLevel::kDebug, Str(std::forward<Args>(args)...));
}
template <typename... Args>
void LogWarning(Args&&... args) {
  if (GetLogLevel() <= LogLevel::kWarning) LogLine(LogLevel::kWarning, Str(std::forward<Args>(args)...));
}
template <typename... Args>
void LogError(Args&&... args) {
  if (GetLogLevel() <= LogLevel::kError) LogLine(LogLevel::kError, Str(std::forward<Args>(args)...));
}

}  // namespace viewaug
