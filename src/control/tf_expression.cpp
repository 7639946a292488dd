// Parser for transfer functions printed as in the dissertation (Fig. 4.7, Table 6.1):
//   0.296 (z-0.7)/(z-1) * (z^2-1.922z+0.966)/(z^2-1.719z+0.757)
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "control/controller.hpp"
#include "units/quantity.hpp"

namespace piezo::control {
namespace {

using Poly = std::vector<double>;  // ascending coefficients, degree <= 2

// Folds factor pairs b/a into sections (descending coefficients, normalised by a's leading one).
void add_section(const Poly& b, const Poly& a, ParsedTf& out) {
  const int db = static_cast<int>(b.size()) - 1, da = static_cast<int>(a.size()) - 1;
  if (da == 0) {  // constant over constant: fold into the gain
    out.gain *= b[0] / a[0];
    return;
  }
  Section sec;
  sec.order = da;
  sec.label = "section";
  const double a0 = a[da];
  for (int j = 0; j <= da; ++j) {
    sec.a[j] = a[da - j] / a0;
    const int bj = da - j;  // power of z for descending index j
    sec.b[j] = bj <= db ? b[bj] / a0 : 0.0;
  }
  out.sections.push_back(sec);
}

Poly times(const Poly& p, const Poly& q) {
  Poly r(p.size() + q.size() - 1, 0.0);
  for (size_t i = 0; i < p.size(); ++i)
    for (size_t j = 0; j < q.size(); ++j) r[i + j] += p[i] * q[j];
  return r;
}

int degree(const Poly& p) { return static_cast<int>(p.size()) - 1; }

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
        grouped[i] = times(grouped[i], p);
        room[i] -= degree(p);
        placed = true;
        break;
      }
    if (!placed) return false;
  }
  return true;
}

class Parser {
 public:
  explicit Parser(const std::string& s) : s_(s) {}

  ParsedTf parse() {
    if (s_.size() > kMaxTfLength)
      throw std::invalid_argument(fmt::format("transfer function is {} characters long (at most {})", s_.size(), kMaxTfLength));
    ParsedTf out;
    std::vector<std::vector<double>> nums, dens;  // ascending coefficients
    bool divide = false, any = false;
    skip();
    while (pos_ < s_.size()) {
      if (peek() == '*' || peek() == '/') {
        if (!any) fail("expected a factor before an operator");
        divide = next() == '/';
        skip();
      }
      if (peek() == '(') {
        ++pos_;
        auto p = poly();
        skip();
        if (peek() != ')') fail("expected ')'");
        ++pos_;
        auto& list = divide ? dens : nums;
        if (list.size() >= kMaxTfFactors)
          fail(fmt::format("more than {} {} factors", kMaxTfFactors, divide ? "denominator" : "numerator"));
        list.push_back(p);
      } else if (std::isdigit(static_cast<unsigned char>(peek())) || peek() == '.' || peek() == '-' ||
                 peek() == '+') {
        double v = number();
        if (divide) {
          if (v == 0.0) fail("division by zero");
          out.gain /= v;
        } else {
          out.gain *= v;
        }
      } else if (peek() == 'z') {
        fail("write polynomial factors in parentheses, e.g. (z-0.7)");
      } else {
        fail(fmt::format("unexpected '{}'", peek()));
      }
      any = true;
      divide = false;
      skip();
    }
    if (!any) fail("empty transfer function");
    int deg_num = 0, deg_den = 0;
    for (const auto& p : nums) deg_num += degree(p);
    for (const auto& p : dens) deg_den += degree(p);
    if (deg_num > deg_den)
      throw std::invalid_argument(fmt::format(
          "transfer function '{}' is improper (numerator degree {} > denominator degree {})", shown(), deg_num, deg_den));
    const size_t n = std::max(nums.size(), dens.size());
    bool paired = true;  // the i-th numerator over the i-th denominator, as printed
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
            "transfer function '{}': the numerator factors cannot be grouped into proper sections of degree <= 2", shown()));
      for (size_t i = 0; i < dens.size(); ++i) add_section(grouped[i], dens[i], out);
    }
    return out;
  }

 private:
  [[noreturn]] void fail(const std::string& why) const {
    throw std::invalid_argument(fmt::format("transfer function '{}': {} at character {}", shown(), why, pos_ + 1));
  }
  void skip() {
    while (pos_ < s_.size() && (std::isspace(static_cast<unsigned char>(s_[pos_])))) ++pos_;
    // Accept U+00B7 / U+00D7 as multiplication.
    if (pos_ + 1 < s_.size() && static_cast<unsigned char>(s_[pos_]) == 0xC2 &&
        (static_cast<unsigned char>(s_[pos_ + 1]) == 0xB7 || static_cast<unsigned char>(s_[pos_ + 1]) == 0x97)) {
      pos_ += 2;
      skip();
    }
  }
  // The text as echoed in messages: long input is cut around nothing, just shortened.
  std::string shown() const { return s_.size() <= 80 ? s_ : s_.substr(0, 80) + "..."; }
  char peek() const { return pos_ < s_.size() ? s_[pos_] : '\0'; }
  char next() { return s_[pos_++]; }
  double number() {
    double v = 0.0;
    const size_t used = units::scan_number(std::string_view(s_).substr(pos_), v);
    if (used == 0) fail("expected a number");
    if (!std::isfinite(v)) fail("number is not finite");
    pos_ += used;
    return v;
  }
  // polynomial in z, degree <= 2, returned in ascending powers
  std::vector<double> poly() {
    std::vector<double> c(3, 0.0);
    bool first = true;
    int maxdeg = 0;
    while (true) {
      skip();
      if (peek() == ')') break;
      double sign = 1.0;
      if (peek() == '+' || peek() == '-') {
        sign = next() == '-' ? -1.0 : 1.0;
        skip();
      } else if (!first) {
        fail("expected '+' or '-'");
      }
      double coef = 1.0;
      bool have_coef = false;
      if (std::isdigit(static_cast<unsigned char>(peek())) || peek() == '.') {
        coef = number();
        have_coef = true;
        skip();
        if (peek() == '*') {
          ++pos_;
          skip();
        }
      }
      int deg = 0;
      if (peek() == 'z') {
        ++pos_;
        deg = 1;
        skip();
        if (peek() == '^') {
          ++pos_;
          skip();
          double d = number();
          if (d != std::floor(d) || d < 0) fail("exponent must be a whole number");
          if (d > 2) fail("factors of degree > 2 are not supported; write them as a product of sections");
          deg = static_cast<int>(d);
        }
      } else if (!have_coef) {
        fail("expected a term");
      }
      if (deg > 2) fail("factors of degree > 2 are not supported; write them as a product of sections");
      c[deg] += sign * coef;
      maxdeg = std::max(maxdeg, deg);
      first = false;
    }
    if (first) fail("empty factor");
    c.resize(maxdeg + 1);
    while (c.size() > 1 && c.back() == 0.0) c.pop_back();
    if (c.size() == 1 && c[0] == 0.0) fail("factor is zero");
    return c;
  }

  const std::string& s_;
  size_t pos_ = 0;
};

}  // namespace

ParsedTf parse_tf(const std::string& text) { return Parser(text).parse(); }

}  // namespace piezo::control
