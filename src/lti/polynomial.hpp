#pragma once
/// @file polynomial.hpp
/// Real polynomials in descending powers (p[0] x^n + ... + p[n]), as transfer functions print
/// them. Roots come from the eigenvalues of the balanced companion matrix.

#include <algorithm>
#include <array>
#include <complex>
#include <cstddef>
#include <span>
#include <vector>

namespace piezo::lti {

using Poly = std::vector<double>;
using Complex = std::complex<double>;
/// Read-only coefficients (a Poly converts implicitly).
using PolyView = std::span<const double>;

/// Degree up to which root finding and the span functions below work without heap allocation.
constexpr std::size_t kStackDegree = 32;

/// Scratch buffer for hot paths: on the stack up to N elements, on the heap beyond (then it
/// allocates, once per construction).
template <class T, std::size_t N = 2 * kStackDegree + 2>
class SmallBuf {
 public:
  explicit SmallBuf(std::size_t n, T fill = T{}) : n_(n) {
    if (n > N) heap_.assign(n, fill);
    else std::fill_n(inl_.begin(), n, fill);
  }
  T* data() { return n_ > N ? heap_.data() : inl_.data(); }
  const T* data() const { return n_ > N ? heap_.data() : inl_.data(); }
  std::size_t size() const { return n_; }
  T& operator[](std::size_t i) { return data()[i]; }
  const T& operator[](std::size_t i) const { return data()[i]; }
  std::span<T> span() { return {data(), n_}; }
  std::span<const T> span() const { return {data(), n_}; }
  /// Shrinks the logical size (never grows it).
  void shrink(std::size_t n) { n_ = std::min(n, n_); }

 private:
  std::array<T, N> inl_;
  std::vector<T> heap_;
  std::size_t n_;
};

/// Product p * q.
Poly poly_mul(const Poly& p, const Poly& q);
/// Sum a*p + b*q, aligned at the constant term.
Poly poly_axpby(double a, const Poly& p, double b, const Poly& q);
/// Product into out (size p.size() + q.size() - 1), no allocation.
void poly_mul_to(PolyView p, PolyView q, std::span<double> out);
/// Drops leading coefficients with |c| <= tol * max|p| (exact zeros when tol = 0). Keeps one.
Poly poly_trim(const Poly& p, double tol = 0.0);
/// The same as a view into p (no copy; a view of one zero for an empty p).
PolyView poly_trim_view(PolyView p, double tol = 0.0);
/// Degree after poly_trim(p, 0) (-1 for the zero polynomial).
int poly_degree(PolyView p);
/// p(x) by Horner.
Complex poly_eval(PolyView p, Complex x);
/// p(x) by Horner in double-double arithmetic (error-free transformations with FMA): the result is
/// accurate to about eps + cond * eps^2 instead of cond * eps, which matters on the unit circle
/// near z = 1 where a fast-sampled polynomial is a small difference of large terms.
Complex poly_eval_accurate(PolyView p, Complex x);
/// poly_eval_accurate of p and q at the same x in one pass (the same values, twice the
/// instruction-level parallelism).
void poly_eval_accurate_pair(PolyView p, PolyView q, Complex x, Complex& vp, Complex& vq);
/// p(x) and p'(x) in one Horner pass.
void poly_eval_d(PolyView p, Complex x, Complex& value, Complex& derivative);
/// All roots of p (degree after trimming exact leading zeros). Zero roots from trailing zeros
/// are returned exactly; the rest from a balanced companion matrix (as LAPACK's geev would).
std::vector<Complex> poly_roots(const Poly& p);
/// The same into out (capacity >= degree of p); returns the number of roots. No allocation up to
/// degree kStackDegree.
std::size_t poly_roots_to(PolyView p, std::span<Complex> out);
/// Monic real polynomial with the given roots (complex roots must come in conjugate pairs).
Poly poly_from_roots(const std::vector<Complex>& roots);
/// (1-w)^n p((1+w)/(1-w)) for deg p <= n: the bilinear map from z to w, which takes the unit
/// circle to the imaginary axis and z = 1 to w = 0.
Poly poly_bilinear(const Poly& p, std::size_t n);
/// The same into out (size n + 1), no allocation up to n = kStackDegree.
void poly_bilinear_to(PolyView p, std::size_t n, std::span<double> out);
/// Roots of a polynomial in z found in the w-plane and mapped back: accurate for the root
/// clusters near z = 1 that fast sampling produces. Roots the map sends to w = infinity are z = -1.
std::vector<Complex> poly_roots_z(const Poly& p);
/// The same into out (capacity >= degree of p); returns the number of roots. No allocation up to
/// degree kStackDegree. With polish = false the roots are left as the w-plane solve gives them
/// (for a caller that polishes only the few it needs).
std::size_t poly_roots_z_to(PolyView p, std::span<Complex> out, bool polish = true);
/// Polishes roots[i] of p by Newton's method in double-double (steps that shrink |p| and stay
/// within a tenth of the distance to the nearest other root); snaps a rounding-level imaginary
/// part to zero.
void poly_polish_root_z(PolyView p, std::span<Complex> roots, std::size_t i);
/// q(x) = p(-x).
Poly poly_reflect_sign(const Poly& p);

}  // namespace piezo::lti
