// The controller's sections from a transfer function written as text, e.g. as the dissertation
// prints it (Fig. 4.7, Table 6.1):
//   0.296 (z-0.7)/(z-1) * (z^2-1.922z+0.966)/(z^2-1.719z+0.757)
// The text is parsed by the one transfer-function parser, lti::parse_factored (any degree);
// this file only maps its factors onto first- and second-order sections.
#include <algorithm>
#include <cmath>
#include <complex>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "control/controller.hpp"
#include "lti/expression.hpp"
#include "lti/polynomial.hpp"

namespace piezo::control {
namespace {

using lti::Poly;  // descending coefficients

int degree(const Poly& p) { return static_cast<int>(p.size()) - 1; }

// The section b/a (descending coefficients, normalised by a's leading one; deg b <= deg a <= 2).
void add_section(const Poly& b, const Poly& a, ParsedTf& out) {
  const int db = degree(b), da = degree(a);
  if (da == 0) {  // constant over constant: fold into the gain
    out.gain *= b[0] / a[0];
    return;
  }
  Section sec;
  sec.order = da;
  sec.label = "section";
  const double a0 = a[0];
  for (int j = 0; j <= da; ++j) {
    sec.a[j] = a[j] / a0;
    const int power = da - j;  // power of z of descending index j
    sec.b[j] = power <= db ? b[db - power] / a0 : 0.0;
  }
  out.sections.push_back(sec);
}

// A factor of degree > 2 as real factors of degree <= 2 with the same product: its roots (found
// in the w-plane, accurate near z = 1), complex pairs as quadratics, real roots paired in
// ascending order (one first-order factor when their number is odd). The leading coefficient
// stays in the first factor. Factors of degree <= 2 are kept as written.
std::vector<Poly> split(const Poly& p) {
  if (degree(p) <= 2) return {p};
  const std::vector<lti::Complex> roots = lti::poly_roots_z(p);
  std::vector<double> real;
  std::vector<Poly> out;
  for (const auto& r : roots) {
    if (r.imag() == 0.0) real.push_back(r.real());
    else if (r.imag() > 0.0) out.push_back({1.0, -2.0 * r.real(), std::norm(r)});
  }
  if (real.size() + 2 * out.size() != roots.size())  // a complex root without its conjugate
    throw std::invalid_argument("a factor of degree > 2 has complex roots that do not come in conjugate pairs");
  std::sort(real.begin(), real.end());
  for (std::size_t i = 0; i < real.size(); i += 2)
    out.push_back(i + 1 < real.size() ? Poly{1.0, -(real[i] + real[i + 1]), real[i] * real[i + 1]} : Poly{1.0, -real[i]});
  for (double& c : out.front()) c *= p.front();
  return out;
}

// When the i-th numerator over the i-th denominator is not proper for every i, the numerator
// factors are regrouped: each denominator takes numerator factors (largest first) while their
// degrees sum to at most its own. With degrees 1 and 2 this finds a proper grouping whenever
// one exists. Returns false when none exists (the whole function is then improper or a
// numerator factor is left over).
bool regroup(std::vector<Poly> nums, const std::vector<Poly>& dens, std::vector<Poly>& grouped) {
  std::stable_sort(nums.begin(), nums.end(), [](const Poly& p, const Poly& q) { return degree(p) > degree(q); });
  std::vector<size_t> order(dens.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t i, size_t j) { return degree(dens[i]) > degree(dens[j]); });
  grouped.assign(dens.size(), Poly{1.0});
  std::vector<int> room(dens.size());
  for (size_t i = 0; i < dens.size(); ++i) room[i] = degree(dens[i]);
  for (const auto& p : nums) {
    bool placed = false;
    for (size_t i : order)
      if (degree(p) <= room[i]) {
        grouped[i] = lti::poly_mul(grouped[i], p);
        room[i] -= degree(p);
        placed = true;
        break;
      }
    if (!placed) return false;
  }
  return true;
}

}  // namespace

ParsedTf parse_tf(const std::string& text) {
  if (text.size() > kMaxTfLength)
    throw std::invalid_argument(fmt::format("transfer function is {} characters long (at most {})", text.size(), kMaxTfLength));
  // The text as echoed in messages: long input is shortened.
  const std::string shown = text.size() <= 80 ? text : text.substr(0, 80) + "...";
  lti::FactoredRational f;
  try {
    f = lti::parse_factored(text, 'z');
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("transfer function '{}': {}", shown, e.what()));
  }
  for (const auto* side : {&f.num, &f.den})
    if (side->size() > kMaxTfFactors)
      throw std::invalid_argument(fmt::format("transfer function '{}': more than {} {} factors", shown, kMaxTfFactors,
                                              side == &f.num ? "numerator" : "denominator"));
  int deg_num = 0, deg_den = 0;
  for (const auto& p : f.num) deg_num += degree(p);
  for (const auto& p : f.den) deg_den += degree(p);
  if (deg_num > deg_den)
    throw std::invalid_argument(fmt::format(
        "transfer function '{}' is improper (numerator degree {} > denominator degree {})", shown, deg_num, deg_den));
  std::vector<Poly> nums, dens;
  for (const auto& p : f.num)
    for (auto& q : split(p)) nums.push_back(std::move(q));
  for (const auto& p : f.den)
    for (auto& q : split(p)) dens.push_back(std::move(q));
  ParsedTf out;
  out.gain = f.gain;
  const size_t n = std::max(nums.size(), dens.size());
  bool paired = true;  // the i-th numerator over the i-th denominator, as written
  for (size_t i = 0; i < n; ++i) {
    const int db = i < nums.size() ? degree(nums[i]) : 0, da = i < dens.size() ? degree(dens[i]) : 0;
    paired = paired && db <= da;
  }
  if (paired) {
    for (size_t i = 0; i < n; ++i)
      add_section(i < nums.size() ? nums[i] : Poly{1.0}, i < dens.size() ? dens[i] : Poly{1.0}, out);
  } else {
    std::vector<Poly> grouped;
    if (!regroup(nums, dens, grouped))
      throw std::invalid_argument(fmt::format(
          "transfer function '{}': the numerator factors cannot be grouped into proper sections of degree <= 2", shown));
    for (size_t i = 0; i < dens.size(); ++i) add_section(grouped[i], dens[i], out);
  }
  return out;
}

}  // namespace piezo::control
