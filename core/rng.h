// Deterministic random numbers that do not depend on the standard library's distributions
// (which differ between implementations) nor on thread scheduling: every random decision is
// drawn from an Rng seeded by DeriveSeed(...) from the manifest seed and the item's identity,
// as pbrt seeds per (pixel, sample index).
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

namespace viewaug {

// SplitMix64 finaliser: a bijective 64-bit mixer.
inline uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// FNV-1a of a string, then mixed.
inline uint64_t HashString(std::string_view s) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return Mix64(h);
}

// HashString as 16 lower-case hex digits: the cache keys stored in provenance and key files.
inline std::string HexHash(std::string_view s) {
  static const char* kDigits = "0123456789abcdef";
  uint64_t h = HashString(s);
  std::string out(16, '0');
  for (int i = 15; i >= 0; --i, h >>= 4) out[i] = kDigits[h & 15];
  return out;
}

// Seed for one item: (base seed, image id, object index, view index). Ensures: the same
// arguments give the same seed on every machine, thread count and shard layout.
inline uint64_t DeriveSeed(uint64_t base, std::string_view image_id, int64_t object = -1,
                           int64_t view = -1) {
  uint64_t h = Mix64(base ^ 0x5eed5eed5eed5eedull);
  h = Mix64(h ^ HashString(image_id));
  h = Mix64(h ^ static_cast<uint64_t>(object + 1) * 0x9e3779b97f4a7c15ull);
  h = Mix64(h ^ static_cast<uint64_t>(view + 1) * 0xc2b2ae3d27d4eb4full);
  return h;
}

// xoshiro256** (Blackman & Vigna), seeded through SplitMix64.
class Rng {
 public:
  explicit Rng(uint64_t seed = 0) {
    uint64_t x = seed;
    for (auto& s : s_) {
      x += 0x9e3779b97f4a7c15ull;
      s = Mix64(x);
    }
  }
  uint64_t Next() {
    const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }
  // Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n). Requires n > 0.
  uint64_t UniformInt(uint64_t n) { return static_cast<uint64_t>(Uniform() * static_cast<double>(n)) % n; }
  // Standard normal (Box-Muller; one value per call, deterministic).
  double Normal() {
    double u1 = Uniform();
    if (u1 < 1e-300) u1 = 1e-300;
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

}  // namespace viewaug
