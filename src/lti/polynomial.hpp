#pragma once
/// @file polynomial.hpp
/// Real polynomials in descending powers (p[0] x^n + ... + p[n]), as transfer functions print
/// them. Roots come from the eigenvalues of the balanced companion matrix.

#include <complex>
#include <vector>

namespace piezo::lti {

using Poly = std::vector<double>;
using Complex = std::complex<double>;

/// Product p * q.
Poly poly_mul(const Poly& p, const Poly& q);
/// Sum a*p + b*q, aligned at the constant term.
Poly poly_axpby(double a, const Poly& p, double b, const Poly& q);
/// Drops leading coefficients with |c| <= tol * max|p| (exact zeros when tol = 0). Keeps one.
Poly poly_trim(const Poly& p, double tol = 0.0);
/// Degree after poly_trim(p, 0) (-1 for the zero polynomial).
int poly_degree(const Poly& p);
/// p(x) by Horner.
Complex poly_eval(const Poly& p, Complex x);
/// p(x) by Horner in double-double arithmetic (error-free transformations with FMA): the result is
/// accurate to about eps + cond * eps^2 instead of cond * eps, which matters on the unit circle
/// near z = 1 where a fast-sampled polynomial is a small difference of large terms.
Complex poly_eval_accurate(const Poly& p, Complex x);
/// p(x) and p'(x) in one Horner pass.
void poly_eval_d(const Poly& p, Complex x, Complex& value, Complex& derivative);
/// All roots of p (degree after trimming exact leading zeros). Zero roots from trailing zeros
/// are returned exactly; the rest from a balanced companion matrix (as LAPACK's geev would).
std::vector<Complex> poly_roots(const Poly& p);
/// Monic real polynomial with the given roots (complex roots must come in conjugate pairs).
Poly poly_from_roots(const std::vector<Complex>& roots);
/// (1-w)^n p((1+w)/(1-w)) for deg p <= n: the bilinear map from z to w, which takes the unit
/// circle to the imaginary axis and z = 1 to w = 0.
Poly poly_bilinear(const Poly& p, std::size_t n);
/// Roots of a polynomial in z found in the w-plane and mapped back: accurate for the root
/// clusters near z = 1 that fast sampling produces. Roots the map sends to w = infinity are z = -1.
std::vector<Complex> poly_roots_z(const Poly& p);
/// q(x) = p(-x).
Poly poly_reflect_sign(const Poly& p);

}  // namespace piezo::lti
