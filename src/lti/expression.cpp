#include "lti/expression.hpp"

#include <cctype>
#include <cmath>
#include <stdexcept>
#include <string_view>

#include <fmt/format.h>

#include "units/quantity.hpp"

namespace piezo::lti {

namespace {

struct Rat {
  Poly num{0.0}, den{1.0};
};

// A parsed sub-expression: its value as one rational function, and the same value as a gain
// times polynomial factors as written (a sum is one factor over one factor).
struct Node {
  Rat r;
  double gain = 1.0;
  std::vector<Poly> num, den;
};

int degree_of(const Poly& p) { return poly_degree(p); }

// Appends a factor (a constant folds into the gain).
void add_factor(const Poly& p, double& gain, std::vector<Poly>& list, bool divide) {
  if (degree_of(p) <= 0) {
    const double c = p.empty() ? 0.0 : p.back();
    gain = divide ? gain / c : gain * c;
  } else {
    list.push_back(p);
  }
}

class Parser {
 public:
  Parser(const std::string& s, char var) : s_(s), var_(var) {}

  Node parse() {
    Node n = expr();
    skip();
    if (i_ < s_.size()) fail(fmt::format("unexpected '{}'", s_[i_]));
    return n;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw std::invalid_argument(fmt::format("at character {}: {}", i_ + 1, what));
  }
  // Blanks, and the middle dot U+00B7 and the sign U+00D7 (they multiply as juxtaposition does).
  void skip() {
    for (;;) {
      while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) ++i_;
      if (i_ + 1 < s_.size() && ((static_cast<unsigned char>(s_[i_]) == 0xC2 && static_cast<unsigned char>(s_[i_ + 1]) == 0xB7) ||
                                 (static_cast<unsigned char>(s_[i_]) == 0xC3 && static_cast<unsigned char>(s_[i_ + 1]) == 0x97)))
        i_ += 2;
      else
        return;
    }
  }
  bool peek(char c) {
    skip();
    return i_ < s_.size() && s_[i_] == c;
  }
  // True when the next character starts a primary (juxtaposition multiplies).
  bool starts_primary() {
    skip();
    if (i_ >= s_.size()) return false;
    const char c = s_[i_];
    return c == '(' || c == var_ || std::isdigit(static_cast<unsigned char>(c)) || c == '.';
  }

  Rat checked(Rat r) const {
    r.num = poly_trim(r.num);
    r.den = poly_trim(r.den);
    if (degree_of(r.num) > kMaxExpressionDegree || degree_of(r.den) > kMaxExpressionDegree)
      throw std::invalid_argument(fmt::format("degree above {}", kMaxExpressionDegree));
    // Keep the numbers in range: the denominator's largest coefficient is 1.
    double m = 0.0;
    for (double c : r.den) m = std::max(m, std::abs(c));
    if (m == 0.0) fail("division by zero");
    for (double& c : r.num) c /= m;
    for (double& c : r.den) c /= m;
    for (const Poly* p : {&r.num, &r.den})
      for (double c : *p)
        if (!std::isfinite(c)) fail("a coefficient is not finite");
    return r;
  }
  Node add(const Node& a, const Node& b, double sign) const {
    Node n;
    n.r = checked({poly_axpby(1.0, poly_mul(a.r.num, b.r.den), sign, poly_mul(b.r.num, a.r.den)), poly_mul(a.r.den, b.r.den)});
    add_factor(n.r.num, n.gain, n.num, false);
    add_factor(n.r.den, n.gain, n.den, true);
    return n;
  }
  Node mul(const Node& a, const Node& b) const {
    Node n;
    n.r = checked({poly_mul(a.r.num, b.r.num), poly_mul(a.r.den, b.r.den)});
    n.gain = a.gain * b.gain;
    n.num = a.num;
    n.num.insert(n.num.end(), b.num.begin(), b.num.end());
    n.den = a.den;
    n.den.insert(n.den.end(), b.den.begin(), b.den.end());
    return n;
  }
  Node div(const Node& a, const Node& b) const {
    if (degree_of(b.r.num) < 0) fail("division by zero");
    Node n;
    n.r = checked({poly_mul(a.r.num, b.r.den), poly_mul(a.r.den, b.r.num)});
    n.gain = a.gain / b.gain;
    n.num = a.num;
    n.num.insert(n.num.end(), b.den.begin(), b.den.end());
    n.den = a.den;
    n.den.insert(n.den.end(), b.num.begin(), b.num.end());
    return n;
  }
  static Node constant(double v) {
    Node n;
    n.r = Rat{{v}, {1.0}};
    n.gain = v;
    return n;
  }

  Node expr() {
    Node r = term();
    for (;;) {
      if (peek('+')) {
        ++i_;
        r = add(r, term(), 1.0);
      } else if (peek('-')) {
        ++i_;
        r = add(r, term(), -1.0);
      } else {
        return r;
      }
    }
  }
  Node term() {
    Node r = factor();
    for (;;) {
      if (peek('*')) {
        ++i_;
        r = mul(r, factor());
      } else if (peek('/')) {
        ++i_;
        r = div(r, factor());
      } else if (starts_primary()) {
        r = mul(r, factor());
      } else {
        return r;
      }
    }
  }
  Node factor() {
    if (peek('-')) {
      ++i_;
      Node r = factor();
      for (double& c : r.r.num) c = -c;
      r.gain = -r.gain;
      return r;
    }
    if (peek('+')) {
      ++i_;
      return factor();
    }
    Node base = primary();
    if (!peek('^')) return base;
    ++i_;
    skip();
    bool negative = false;
    if (i_ < s_.size() && (s_[i_] == '-' || s_[i_] == '+')) negative = s_[i_++] == '-';
    const std::size_t start = i_;
    long n = 0;
    while (i_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[i_]))) {
      n = n * 10 + (s_[i_++] - '0');
      if (n > kMaxExpressionDegree) fail(fmt::format("exponent above {} (a whole number is expected)", kMaxExpressionDegree));
    }
    if (i_ == start) fail("expected an integer exponent after '^'");
    if (i_ < s_.size() && (s_[i_] == '.' || s_[i_] == 'e' || s_[i_] == 'E'))
      fail("the exponent must be a whole number");
    Node r = constant(1.0);
    for (long k = 0; k < n; ++k) r = mul(r, base);
    return negative ? div(constant(1.0), r) : r;
  }
  Node primary() {
    skip();
    if (i_ >= s_.size()) fail("unexpected end, expected a number, '" + std::string(1, var_) + "' or '('");
    const char c = s_[i_];
    if (c == '(') {
      ++i_;
      Node r = expr();
      if (!peek(')')) fail("expected ')'");
      ++i_;
      return r;
    }
    if (c == var_) {
      ++i_;
      Node n;
      n.r = Rat{{1.0, 0.0}, {1.0}};
      n.num.push_back({1.0, 0.0});
      return n;
    }
    if (std::isdigit(static_cast<unsigned char>(c)) || c == '.') {
      double v = 0.0;
      const std::size_t used = units::scan_number(std::string_view(s_).substr(i_), v);
      if (used == 0) fail("expected a number");
      if (!std::isfinite(v)) fail("number out of range");
      i_ += used;
      return constant(v);
    }
    fail(fmt::format("unexpected '{}' (expected a number, '{}' or '(')", c, var_));
  }

  const std::string& s_;
  char var_;
  std::size_t i_ = 0;
};

}  // namespace

ParsedRational parse_rational(const std::string& text, char var) {
  Rat r = Parser(text, var).parse().r;
  if (degree_of(r.den) < 0) throw std::invalid_argument("the denominator is zero");
  const double lead = r.den.front();
  for (double& c : r.num) c /= lead;
  for (double& c : r.den) c /= lead;
  ParsedRational out;
  out.num = std::move(r.num);
  out.den = std::move(r.den);
  return out;
}

FactoredRational parse_factored(const std::string& text, char var) {
  Node n = Parser(text, var).parse();
  FactoredRational out;
  out.gain = n.gain;
  out.num = std::move(n.num);
  out.den = std::move(n.den);
  return out;
}

}  // namespace piezo::lti
