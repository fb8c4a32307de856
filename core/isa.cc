#include "core/isa.h"

#include <atomic>
#include <cstdlib>

#include "core/error.h"

namespace viewaug {
namespace {

// -1: no override; else static_cast<int>(Isa).
std::atomic<int> g_override{-1};

Isa BestSupported() {
  if (IsaSupported(Isa::kAvx512)) return Isa::kAvx512;
  if (IsaSupported(Isa::kAvx2)) return Isa::kAvx2;
  return Isa::kScalar;
}

// VIEWAUG_ISA, or the best supported; validated once.
Isa FromEnvironment() {
  const char* env = std::getenv("VIEWAUG_ISA");
  if (!env || !*env) return BestSupported();
  const std::optional<Isa> isa = ParseIsa(env);
  if (!isa) throw InputError(Str("VIEWAUG_ISA: '", env, "' is not one of avx512, avx2, scalar"));
  if (!IsaSupported(*isa)) throw InputError(Str("VIEWAUG_ISA: this CPU lacks ", IsaName(*isa)));
  return *isa;
}

}  // namespace

const char* IsaName(Isa isa) {
  switch (isa) {
    case Isa::kAvx512: return "avx512";
    case Isa::kAvx2: return "avx2";
    case Isa::kScalar: break;
  }
  return "scalar";
}

std::optional<Isa> ParseIsa(const std::string& name) {
  for (Isa isa : {Isa::kScalar, Isa::kAvx2, Isa::kAvx512})
    if (name == IsaName(isa)) return isa;
  return std::nullopt;
}

bool IsaSupported(Isa isa) {
#if defined(__x86_64__)
  static const bool avx2 = [] {
    __builtin_cpu_init();  // may run before libgcc's own initialiser (static constructors)
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }();
  static const bool avx512 = [] {
    __builtin_cpu_init();
    return avx2 && __builtin_cpu_supports("avx512f");
  }();
  switch (isa) {
    case Isa::kAvx512: return avx512;
    case Isa::kAvx2: return avx2;
    case Isa::kScalar: return true;
  }
  return false;
#else
  return isa == Isa::kScalar;
#endif
}

Isa ActiveIsa() {
  const int o = g_override.load(std::memory_order_relaxed);
  if (o >= 0) return static_cast<Isa>(o);
  static const Isa from_env = FromEnvironment();  // a throw leaves it unset: it throws again
  return from_env;
}

void SetIsaOverride(std::optional<Isa> isa) {
  if (isa && !IsaSupported(*isa)) throw InputError(Str("this CPU lacks ", IsaName(*isa)));
  g_override.store(isa ? static_cast<int>(*isa) : -1, std::memory_order_relaxed);
}

}  // namespace viewaug
