// PASCAL VOC "comp3" detection results files (DESIGN.md, CLI contract): one detection a line,
//   image_id score x1 y1 x2 y2
// separated by spaces or tabs, box in VOC 1-based inclusive pixel coordinates. This is the
// format of the devkit's comp3_det_<set>_<class>.txt, read there with
// textread(..., '%s %f %f %f %f %f').
#pragma once

#include <string>
#include <vector>

#include "core/io.h"
#include "eval/detection.h"

namespace viewaug::eval {

// Parses comp3 text. `source` names the input in error messages ("dets.txt").
// Accepts: blank (or whitespace-only) lines, which are skipped; "\r\n" line ends; numbers in
// any strtod form ("0.5", "1e-3", "-2").
// Throws InputError "SOURCE:LINE: problem" for: a field count other than 6; a field that is
// not a number; a NaN or infinite score or coordinate; x2 < x1 or y2 < y1 (VOC boxes are
// inclusive, so x2 == x1 is a one-pixel box and allowed).
// Ensures: the detections in file order (the order that breaks score ties, see eval/ap.h).
std::vector<Detection> ParseComp3(const std::string& text, const std::string& source);

// Reads a comp3 file (ReadFile errors for a missing or unreadable file).
std::vector<Detection> ReadComp3(const fs::path& path);

// Formats detections as comp3 text, one line each with "\n" ends. Numbers are written in the
// shortest form that reads back to the same double, so ParseComp3(FormatComp3(d)) == d.
// Requires: image ids without whitespace and non-empty (VA_CHECK).
std::string FormatComp3(const std::vector<Detection>& detections);

// Writes FormatComp3(detections) atomically (core/io.h).
void WriteComp3(const fs::path& path, const std::vector<Detection>& detections);

}  // namespace viewaug::eval
