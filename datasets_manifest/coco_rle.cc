#include "datasets_manifest/coco_rle.h"

#include <limits>

#include "core/error.h"

namespace viewaug {

int64_t CocoRle::Area() const {
  int64_t a = 0;
  for (size_t i = 1; i < counts.size(); i += 2) a += counts[i];
  return a;
}

CocoRle EncodeRle(const cv::Mat& mask) {
  VA_CHECK(mask.empty() || mask.type() == CV_8UC1, "EncodeRle needs a CV_8UC1 mask");
  CocoRle rle;
  rle.height = mask.rows;
  rle.width = mask.cols;
  if (mask.empty()) return rle;
  bool current = false;  // runs start with 0s
  uint32_t run = 0;
  for (int x = 0; x < mask.cols; ++x) {
    for (int y = 0; y < mask.rows; ++y) {
      const bool v = mask.at<uint8_t>(y, x) != 0;
      if (v != current) {
        rle.counts.push_back(run);
        run = 0;
        current = v;
      }
      ++run;
    }
  }
  rle.counts.push_back(run);
  return rle;
}

cv::Mat DecodeRle(const CocoRle& rle) {
  if (rle.height < 0 || rle.width < 0)
    throw InputError(Str("RLE size [", rle.height, ", ", rle.width, "] is negative"));
  const int64_t n = int64_t(rle.height) * rle.width;
  int64_t sum = 0;
  for (uint32_t c : rle.counts) sum += c;
  if (sum != n)
    throw InputError(Str("RLE counts sum to ", sum, ", not height * width = ", rle.height, " * ",
                         rle.width, " = ", n));
  cv::Mat m(rle.height, rle.width, CV_8UC1, cv::Scalar(0));
  // Column-major: pixel p is at row p % h, column p / h.
  int64_t p = 0;
  for (size_t i = 0; i < rle.counts.size(); ++i) {
    if (i % 2 == 1)
      for (int64_t q = p; q < p + rle.counts[i]; ++q)
        m.at<uint8_t>(int(q % rle.height), int(q / rle.height)) = 255;
    p += rle.counts[i];
  }
  return m;
}

std::string RleCountsToString(const std::vector<uint32_t>& counts) {
  // maskApi.c rleToString, verbatim in logic (including "i > 2": the first three counts are
  // stored as they are).
  std::string s;
  for (size_t i = 0; i < counts.size(); ++i) {
    int64_t x = counts[i];
    if (i > 2) x -= counts[i - 2];
    bool more = true;
    while (more) {
      int c = int(x & 0x1f);
      x >>= 5;  // arithmetic shift: negative differences end at -1
      more = (c & 0x10) ? x != -1 : x != 0;
      if (more) c |= 0x20;
      s += char(c + 48);
    }
  }
  return s;
}

std::vector<uint32_t> RleCountsFromString(const std::string& s, const std::string& where) {
  std::vector<uint32_t> counts;
  size_t p = 0;
  while (p < s.size()) {
    int64_t x = 0;
    int k = 0;
    bool more = true;
    while (more) {
      if (p >= s.size())
        throw InputError(Str(where, ": compressed RLE counts end inside a number"));
      const int c = int(static_cast<unsigned char>(s[p])) - 48;
      if (c < 0 || c > 63)
        throw InputError(Str(where, ": compressed RLE counts hold the character '", s[p],
                             "' (expected '0'..'o')"));
      if (k >= 7) throw InputError(Str(where, ": compressed RLE count is too long"));
      x |= int64_t(c & 0x1f) << (5 * k);
      more = (c & 0x20) != 0;
      ++p;
      ++k;
      if (!more && (c & 0x10)) x |= -(int64_t(1) << (5 * k));  // sign-extend
    }
    if (counts.size() > 2) x += counts[counts.size() - 2];
    if (x < 0 || x > std::numeric_limits<uint32_t>::max())
      throw InputError(Str(where, ": compressed RLE count ", counts.size() + 1, " is ", x,
                           " (not a run length)"));
    counts.push_back(uint32_t(x));
  }
  return counts;
}

nlohmann::json RleToJson(const CocoRle& rle, bool compressed) {
  nlohmann::json counts;
  if (compressed) {
    counts = RleCountsToString(rle.counts);
  } else {
    counts = nlohmann::json::array();
    for (uint32_t c : rle.counts) counts.push_back(c);
  }
  return {{"counts", std::move(counts)}, {"size", {rle.height, rle.width}}};
}

CocoRle RleFromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object() || !j.contains("counts") || !j.contains("size"))
    throw InputError(Str(where, ": RLE must be an object with \"counts\" and \"size\""));
  const nlohmann::json& size = j["size"];
  auto non_negative_int = [](const nlohmann::json& v) {
    return v.is_number_unsigned() || (v.is_number_integer() && v.get<int64_t>() >= 0);
  };
  // A side above 2^30 px is no image: refused before anything is sized from it.
  auto side = [&](const nlohmann::json& v) {
    return non_negative_int(v) && v.get<uint64_t>() <= (uint64_t(1) << 30);
  };
  if (!size.is_array() || size.size() != 2 || !side(size[0]) || !side(size[1]))
    throw InputError(Str(where, ": RLE \"size\" ", size.dump(),
                         " is not [height, width] (non-negative integers)"));
  CocoRle rle;
  rle.height = size[0].get<int>();
  rle.width = size[1].get<int>();
  const nlohmann::json& c = j["counts"];
  if (c.is_string()) {
    rle.counts = RleCountsFromString(c.get<std::string>(), where);
  } else if (c.is_array()) {
    for (size_t i = 0; i < c.size(); ++i) {
      if (!non_negative_int(c[i]) || c[i].get<uint64_t>() > std::numeric_limits<uint32_t>::max())
        throw InputError(Str(where, ": RLE counts[", i, "] ", c[i].dump(),
                             " is not a non-negative integer"));
      rle.counts.push_back(c[i].get<uint32_t>());
    }
  } else {
    throw InputError(Str(where, ": RLE \"counts\" is neither a list nor a string"));
  }
  int64_t sum = 0;
  for (uint32_t v : rle.counts) sum += v;
  if (sum != int64_t(rle.height) * rle.width)
    throw InputError(Str(where, ": RLE counts sum to ", sum, ", not height * width = ",
                         int64_t(rle.height) * rle.width));
  return rle;
}

}  // namespace viewaug
