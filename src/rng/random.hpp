#pragma once
/// @file random.hpp
/// The one random-number module: portable random numbers for batch runs, sensor noise, scope
/// noise, Sobol shifts and tuning seeds. The same seed gives the same
/// sequence with every compiler and standard library (std::normal_distribution and
/// std::uniform_real_distribution do not: their algorithms are implementation-defined).
///
///  - bits: xoshiro256** 1.0 (Blackman & Vigna, "Scrambled linear pseudorandom number
///    generators", ACM TOMS 2021; reference code xoshiro256starstar.c), its 256-bit state
///    filled from SplitMix64 (Steele, Lea & Flood 2014; reference code splitmix64.c) as the
///    authors recommend;
///  - uniform: the top 53 bits of one draw times 2^-53, in [0, 1);
///  - normal: Marsaglia's polar method with a fixed order of draws (u then v, both 2 U - 1;
///    reject s = u^2 + v^2 outside (0, 1); return u f, then v f, with f = sqrt(-2 ln s / s)).
///    Everything but the one std::log is integer arithmetic or correctly rounded IEEE
///    operations; the log comes from the platform's libm.
///  - seeds: derive_seed(base, index) gives each variant of a batch its own stream, whatever
///    the order or thread in which the variants are evaluated;
///  - box_muller(bits): a standard normal from any 64-bit generator passed in (the scope
///    export's noise draws it from std::mt19937_64, whose sequence the standard fixes).

#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <string_view>

namespace piezo::rng {

/// A seed from text: a whole decimal number in [0, 2^64), nothing else (no sign, no wrap, no
/// saturation). Throws std::invalid_argument("seed 'text': expected a whole number 0..2^64-1").
inline std::uint64_t parse_seed(std::string_view text) {
  std::uint64_t v = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || text.front() == '-' || text.front() == '+' || r.ec != std::errc() || r.ptr != text.data() + text.size()) {
    std::string shown;
    for (char ch : text.substr(0, 40)) shown += static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f ? '?' : ch;
    throw std::invalid_argument("seed '" + shown + (text.size() > 40 ? "...": "") +
                                "': expected a whole number 0..18446744073709551615");
  }
  return v;
}

/// The SplitMix64 output function (a bijection on 64-bit words).
constexpr std::uint64_t splitmix64_mix(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

/// SplitMix64: state += 0x9e3779b97f4a7c15 (2^64 / golden ratio), output splitmix64_mix(state).
/// Seed 0 gives 0xe220a8397b1dcdaf, 0x6e789e6aa1b965f4, 0x06c45d188009454f, ...
class SplitMix64 {
 public:
  static constexpr std::uint64_t kGolden = 0x9e3779b97f4a7c15ULL;
  constexpr explicit SplitMix64(std::uint64_t seed) : x_(seed) {}
  constexpr std::uint64_t next() { return splitmix64_mix(x_ += kGolden); }

 private:
  std::uint64_t x_;
};

/// Seed of variant `index` of a batch with seed `base`: the first SplitMix64 output from the
/// state base ^ (0x9e3779b97f4a7c15 * (index + 1)) (mod 2^64), i.e.
/// splitmix64_mix((base ^ golden * (index + 1)) + golden). For one base, distinct indices give
/// distinct seeds (every step is a bijection of the index).
constexpr std::uint64_t derive_seed(std::uint64_t base, std::uint64_t index) {
  return SplitMix64(base ^ (SplitMix64::kGolden * (index + 1))).next();
}

/// xoshiro256** 1.0; meets the UniformRandomBitGenerator requirements.
class Xoshiro256ss {
 public:
  using result_type = std::uint64_t;
  /// State from four SplitMix64(seed) outputs (never all zero).
  constexpr explicit Xoshiro256ss(std::uint64_t seed) {
    SplitMix64 sm(seed);
    for (auto& w : s_) w = sm.next();
  }
  /// State given directly (for known-answer tests); must not be all zero.
  constexpr Xoshiro256ss(std::uint64_t s0, std::uint64_t s1, std::uint64_t s2, std::uint64_t s3)
      : s_{s0, s1, s2, s3} {}

  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return std::numeric_limits<result_type>::max(); }
  constexpr result_type operator()() { return next(); }

  constexpr std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

 private:
  static constexpr std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4]{};
};

/// A standard normal from two draws of the 64-bit generator `bits` (Box-Muller, cosine branch):
/// u1 = (top 53 bits + 1/2) 2^-53 in (0, 1), u2 = top 53 bits 2^-53, sqrt(-2 ln u1) cos(2 pi u2).
template <class Bits>
double box_muller(Bits& bits) {
  const double u1 = (static_cast<double>(bits() >> 11) + 0.5) * 0x1p-53;
  const double u2 = static_cast<double>(bits() >> 11) * 0x1p-53;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

/// Uniform and normal variates from xoshiro256** (see the file comment for the exact rules).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : bits_(seed) {}

  /// Raw 64 random bits.
  std::uint64_t bits() { return bits_.next(); }
  /// Uniform in [0, 1): (bits >> 11) * 2^-53.
  double uniform() { return static_cast<double>(bits_.next() >> 11) * 0x1.0p-53; }
  /// a + (b - a) * uniform(): uniform in [a, b) (b itself only through rounding).
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  /// Standard normal, Marsaglia's polar method; the second value of each accepted pair is
  /// returned by the next call.
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }
  /// mean + sd * normal().
  double normal(double mean, double sd) { return mean + sd * normal(); }

 private:
  Xoshiro256ss bits_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace piezo::rng
