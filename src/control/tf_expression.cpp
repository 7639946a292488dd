// Parser for transfer functions printed as in the dissertation (Fig. 4.7, Table 6.1):
//   0.296 (z-0.7)/(z-1) * (z^2-1.922z+0.966)/(z^2-1.719z+0.757)
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "control/controller.hpp"

namespace piezo::control {
namespace {

class Parser {
 public:
  explicit Parser(const std::string& s) : s_(s) {}

  ParsedTf parse() {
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
        (divide ? dens : nums).push_back(p);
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
    const size_t n = std::max(nums.size(), dens.size());
    for (size_t i = 0; i < n; ++i) {
      std::vector<double> b = i < nums.size() ? nums[i] : std::vector<double>{1.0};
      std::vector<double> a = i < dens.size() ? dens[i] : std::vector<double>{1.0};
      const int db = static_cast<int>(b.size()) - 1, da = static_cast<int>(a.size()) - 1;
      if (db > da)
        throw std::invalid_argument(fmt::format(
            "transfer function '{}': factor {} is improper (numerator degree {} > denominator degree {})", s_,
            i + 1, db, da));
      if (da == 0) {  // constant over constant: fold into the gain
        out.gain *= b[0] / a[0];
        continue;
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
    return out;
  }

 private:
  [[noreturn]] void fail(const std::string& why) const {
    throw std::invalid_argument(fmt::format("transfer function '{}': {} at character {}", s_, why, pos_ + 1));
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
  char peek() const { return pos_ < s_.size() ? s_[pos_] : '\0'; }
  char next() { return s_[pos_++]; }
  double number() {
    const char* b = s_.c_str() + pos_;
    char* e = nullptr;
    double v = std::strtod(b, &e);
    if (e == b) fail("expected a number");
    if (!std::isfinite(v)) fail("number is not finite");
    pos_ += static_cast<size_t>(e - b);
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
