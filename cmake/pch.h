// The headers nearly every translation unit parses, precompiled once per build when
// VIEWAUG_PCH is ON (CMakeLists.txt): parsing them is most of a cold compile (OpenCV, Eigen,
// nlohmann-json and the standard library took 11 of a test file's 23 s at -O3). Only headers
// whose meaning does not depend on macros a source file defines first belong here.
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
