#include "lti/polynomial.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <limits>

#include <Eigen/Core>

namespace piezo::lti {

void poly_mul_to(PolyView p, PolyView q, std::span<double> r) {
  std::fill(r.begin(), r.end(), 0.0);
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = 0; j < q.size(); ++j) r[i + j] += p[i] * q[j];
}

Poly poly_mul(const Poly& p, const Poly& q) {
  if (p.empty() || q.empty()) return {};
  Poly r(p.size() + q.size() - 1, 0.0);
  poly_mul_to(p, q, r);
  return r;
}

Poly poly_axpby(double a, const Poly& p, double b, const Poly& q) {
  const std::size_t n = std::max(p.size(), q.size());
  Poly r(n, 0.0);
  for (std::size_t i = 0; i < p.size(); ++i) r[n - p.size() + i] += a * p[i];
  for (std::size_t i = 0; i < q.size(); ++i) r[n - q.size() + i] += b * q[i];
  return r;
}

PolyView poly_trim_view(PolyView p, double tol) {
  static constexpr double kZero[1] = {0.0};
  if (p.empty()) return PolyView(kZero, 1);
  double mx = 0.0;
  for (double c : p) mx = std::max(mx, std::abs(c));
  std::size_t i = 0;
  while (i + 1 < p.size() && std::abs(p[i]) <= tol * mx) ++i;
  return p.subspan(i);
}

Poly poly_trim(const Poly& p, double tol) {
  const PolyView v = poly_trim_view(p, tol);
  return Poly(v.begin(), v.end());
}

int poly_degree(PolyView p) {
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p[i] != 0.0) return static_cast<int>(p.size() - 1 - i);
  return -1;
}

Complex poly_eval(PolyView p, Complex x) {
  Complex v = 0.0;
  for (double c : p) v = v * x + c;
  return v;
}

namespace {
// Double-double numbers hi + lo with |lo| <= ulp(hi)/2 (Dekker, Knuth; FMA for the product).
struct DD {
  double hi = 0.0, lo = 0.0;
};
inline DD two_sum(double a, double b) {
  const double s = a + b, bb = s - a;
  return {s, (a - (s - bb)) + (b - bb)};
}
inline DD add(DD a, DD b) {
  DD s = two_sum(a.hi, b.hi);
  s.lo += a.lo + b.lo;
  return two_sum(s.hi, s.lo);
}
inline DD mul(DD a, double b) {
  const double p = a.hi * b;
  const double e = std::fma(a.hi, b, -p) + a.lo * b;
  return two_sum(p, e);
}
inline DD neg(DD a) { return {-a.hi, -a.lo}; }
}  // namespace

Complex poly_eval_accurate(PolyView p, Complex x) {
  DD vr, vi;
  const double xr = x.real(), xi = x.imag();
  for (double c : p) {
    // v = v * x + c
    const DD r = add(add(mul(vr, xr), neg(mul(vi, xi))), DD{c, 0.0});
    const DD i = add(mul(vr, xi), mul(vi, xr));
    vr = r;
    vi = i;
  }
  return {vr.hi + vr.lo, vi.hi + vi.lo};
}

void poly_eval_accurate_pair(PolyView p, PolyView q, Complex x, Complex& vp, Complex& vq) {
  // Both Horner recurrences in one loop (independent chains), the shorter one starting later:
  // its leading zeros leave the double-double value exactly zero, so the results equal
  // poly_eval_accurate's.
  DD pr, pi, qr, qi;
  const double xr = x.real(), xi = x.imag();
  const std::size_t n = std::max(p.size(), q.size()), op = n - p.size(), oq = n - q.size();
  for (std::size_t k = 0; k < n; ++k) {
    const double cp = k >= op ? p[k - op] : 0.0, cq = k >= oq ? q[k - oq] : 0.0;
    const DD r1 = add(add(mul(pr, xr), neg(mul(pi, xi))), DD{cp, 0.0});
    const DD i1 = add(mul(pr, xi), mul(pi, xr));
    const DD r2 = add(add(mul(qr, xr), neg(mul(qi, xi))), DD{cq, 0.0});
    const DD i2 = add(mul(qr, xi), mul(qi, xr));
    pr = r1;
    pi = i1;
    qr = r2;
    qi = i2;
  }
  vp = {pr.hi + pr.lo, pi.hi + pi.lo};
  vq = {qr.hi + qr.lo, qi.hi + qi.lo};
}

void poly_eval_d(PolyView p, Complex x, Complex& value, Complex& derivative) {
  Complex v = 0.0, d = 0.0;
  for (double c : p) {
    d = d * x + v;
    v = v * x + c;
  }
  value = v;
  derivative = d;
}

namespace {
// Diagonal similarity by powers of two so that row and column norms match (Parlett-Reinsch), which
// keeps the eigenvalues of companion matrices accurate when coefficients span many decades.
template <class M>
void balance(M& A) {
  const long n = A.rows();
  bool converged = false;
  for (int iter = 0; iter < 100 && !converged; ++iter) {
    converged = true;
    for (long i = 0; i < n; ++i) {
      double c = 0.0, r = 0.0;
      for (long j = 0; j < n; ++j)
        if (j != i) {
          c += std::abs(A(j, i));
          r += std::abs(A(i, j));
        }
      if (c == 0.0 || r == 0.0) continue;
      double f = 1.0;
      const double s = c + r;
      while (c < r / 2.0) { c *= 2.0; r /= 2.0; f *= 2.0; }
      while (c >= r * 2.0) { c /= 2.0; r *= 2.0; f /= 2.0; }
      if ((c + r) < 0.95 * s) {
        converged = false;
        A.row(i) /= f;
        A.col(i) *= f;
      }
    }
  }
}

// Eigenvalues of an upper Hessenberg matrix by the Francis double-shift QR iteration restricted to
// the active block (EISPACK hqr, as in Numerical Recipes' hqr with a double-precision deflation
// test): no Schur vectors and no updates outside the block, which is all a root finder needs.
// Returns false when a block does not converge in 30 iterations.
template <class M>
bool hessenberg_eigenvalues(M& a, Complex* out) {
  const long n = a.rows();
  constexpr double eps = std::numeric_limits<double>::epsilon();
  double anorm = 0.0;
  for (long i = 0; i < n; ++i)
    for (long j = std::max(i - 1, 0L); j < n; ++j) anorm += std::abs(a(i, j));
  auto sign = [](double v, double s) { return s >= 0.0 ? std::abs(v) : -std::abs(v); };
  long nn = n - 1, l = 0;
  double t = 0.0;
  while (nn >= 0) {
    int its = 0;
    do {
      for (l = nn; l >= 1; --l) {  // look for a small subdiagonal element
        double s = std::abs(a(l - 1, l - 1)) + std::abs(a(l, l));
        if (s == 0.0) s = anorm;
        if (std::abs(a(l, l - 1)) <= eps * s) {
          a(l, l - 1) = 0.0;
          break;
        }
      }
      double x = a(nn, nn);
      if (l == nn) {  // one root found
        out[nn--] = Complex(x + t, 0.0);
      } else {
        double y = a(nn - 1, nn - 1);
        double w = a(nn, nn - 1) * a(nn - 1, nn);
        if (l == nn - 1) {  // two roots found
          const double p = 0.5 * (y - x), q = p * p + w;
          double z = std::sqrt(std::abs(q));
          x += t;
          if (q >= 0.0) {
            z = p + sign(z, p);
            out[nn - 1] = out[nn] = Complex(x + z, 0.0);
            if (z != 0.0) out[nn] = Complex(x - w / z, 0.0);
          } else {
            out[nn] = Complex(x + p, -z);
            out[nn - 1] = Complex(x + p, z);
          }
          nn -= 2;
        } else {
          if (its == 30) return false;
          if (its == 10 || its == 20) {  // exceptional shift
            t += x;
            for (long i = 0; i <= nn; ++i) a(i, i) -= x;
            const double s = std::abs(a(nn, nn - 1)) + std::abs(a(nn - 1, nn - 2));
            y = x = 0.75 * s;
            w = -0.4375 * s * s;
          }
          ++its;
          long m = nn - 2;
          double p = 0.0, q = 0.0, r = 0.0, z = 0.0;
          for (; m >= l; --m) {  // two consecutive small subdiagonal elements
            z = a(m, m);
            r = x - z;
            double s = y - z;
            p = (r * s - w) / a(m + 1, m) + a(m, m + 1);
            q = a(m + 1, m + 1) - z - r - s;
            r = a(m + 2, m + 1);
            s = std::abs(p) + std::abs(q) + std::abs(r);
            p /= s;
            q /= s;
            r /= s;
            if (m == l) break;
            const double u = std::abs(a(m, m - 1)) * (std::abs(q) + std::abs(r));
            const double v = std::abs(p) * (std::abs(a(m - 1, m - 1)) + std::abs(z) + std::abs(a(m + 1, m + 1)));
            if (u <= eps * v) break;
          }
          for (long i = m + 2; i <= nn; ++i) {
            a(i, i - 2) = 0.0;
            if (i != m + 2) a(i, i - 3) = 0.0;
          }
          for (long k = m; k <= nn - 1; ++k) {  // double QR step on rows l..nn, columns m..nn
            if (k != m) {
              p = a(k, k - 1);
              q = a(k + 1, k - 1);
              r = 0.0;
              if (k != nn - 1) r = a(k + 2, k - 1);
              if ((x = std::abs(p) + std::abs(q) + std::abs(r)) != 0.0) {
                p /= x;
                q /= x;
                r /= x;
              }
            }
            const double s = sign(std::sqrt(p * p + q * q + r * r), p);
            if (s == 0.0) continue;
            if (k == m) {
              if (l != m) a(k, k - 1) = -a(k, k - 1);
            } else {
              a(k, k - 1) = -s * x;
            }
            p += s;
            x = p / s;
            y = q / s;
            z = r / s;
            q /= p;
            r /= p;
            for (long j = k; j <= nn; ++j) {
              p = a(k, j) + q * a(k + 1, j);
              if (k != nn - 1) {
                p += r * a(k + 2, j);
                a(k + 2, j) -= p * z;
              }
              a(k + 1, j) -= p * y;
              a(k, j) -= p * x;
            }
            const long mmin = nn < k + 3 ? nn : k + 3;
            for (long i = l; i <= mmin; ++i) {
              p = x * a(i, k) + y * a(i, k + 1);
              if (k != nn - 1) {
                p += z * a(i, k + 2);
                a(i, k + 2) -= p * r;
              }
              a(i, k + 1) -= p * q;
              a(i, k) -= p;
            }
          }
        }
      }
    } while (l < nn - 1);
  }
  return true;
}

// Eigenvalues of the balanced companion matrix of monic-normalised p (degree n >= 1), written to
// out. The companion matrix is upper Hessenberg and balancing keeps it so.
template <class M>
void companion_roots(PolyView p, long n, Complex* out) {
  M A = M::Zero(n, n);
  for (long j = 0; j < n; ++j) A(0, j) = -p[static_cast<std::size_t>(j + 1)] / p[0];
  for (long i = 1; i < n; ++i) A(i, i - 1) = 1.0;
  balance(A);
  if (!hessenberg_eigenvalues(A, out))
    throw std::runtime_error("polynomial roots: eigenvalue iteration did not converge");
}
}  // namespace

std::size_t poly_roots_to(PolyView p_in, std::span<Complex> out) {
  PolyView p = poly_trim_view(p_in, 0.0);
  if (poly_degree(p) <= 0) return 0;
  std::size_t zeros = 0;
  while (p.size() > 1 && p.back() == 0.0) {
    p = p.first(p.size() - 1);
    ++zeros;
  }
  const long n = static_cast<long>(p.size()) - 1;
  if (out.size() < static_cast<std::size_t>(n) + zeros) throw std::invalid_argument("polynomial roots: output too small");
  // Up to kStackDegree on the stack (the analysis hot path), larger ones on the heap.
  using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kStackDegree, kStackDegree>;
  if (n >= 1 && n <= static_cast<long>(kStackDegree)) companion_roots<Small>(p, n, out.data());
  else if (n > static_cast<long>(kStackDegree)) companion_roots<Eigen::MatrixXd>(p, n, out.data());
  for (std::size_t i = 0; i < zeros; ++i) out[static_cast<std::size_t>(n) + i] = Complex(0.0, 0.0);
  return static_cast<std::size_t>(n) + zeros;
}

std::vector<Complex> poly_roots(const Poly& p) {
  std::vector<Complex> roots(p.empty() ? 0 : p.size() - 1);
  roots.resize(poly_roots_to(p, roots));
  return roots;
}

Poly poly_from_roots(const std::vector<Complex>& roots) {
  std::vector<Complex> c{1.0};
  for (const auto& r : roots) {
    c.push_back(0.0);
    for (std::size_t i = c.size() - 1; i > 0; --i) c[i] -= r * c[i - 1];
  }
  Poly p(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) p[i] = c[i].real();
  return p;
}

void poly_bilinear_to(PolyView p, std::size_t n, std::span<double> out) {
  SmallBuf<double> q(n + 1, 0.0);  // q[k] multiplies z^(n-k)
  for (std::size_t i = 0; i < p.size() && i <= n; ++i) q[n + 1 - p.size() + i] = p[i];
  // Horner in the map: S_0 = q_0, S_k = S_{k-1} (1+w) + q_k (1-w)^k, so that
  // S_n = sum_k q_k (1+w)^(n-k) (1-w)^k. Coefficients stored ascending in w while building.
  SmallBuf<double> S(n + 1, 0.0), P(n + 1, 0.0);
  S[0] = q[0];
  P[0] = 1.0;  // (1-w)^0
  for (std::size_t k = 1; k <= n; ++k) {
    for (std::size_t i = k; i > 0; --i) S[i] += S[i - 1];  // S *= (1 + w)
    for (std::size_t i = k; i > 0; --i) P[i] -= P[i - 1];  // P *= (1 - w)
    for (std::size_t i = 0; i <= k; ++i) S[i] += q[k] * P[i];
  }
  for (std::size_t i = 0; i <= n; ++i) out[i] = S[n - i];
}

Poly poly_bilinear(const Poly& p, std::size_t n) {
  Poly out(n + 1, 0.0);
  poly_bilinear_to(p, n, out);
  return out;
}

std::size_t poly_roots_z_to(PolyView p_in, std::span<Complex> z, bool polish) {
  const PolyView p = poly_trim_view(p_in, 0.0);
  const int n = poly_degree(p);
  if (n <= 0) return 0;
  if (z.size() < static_cast<std::size_t>(n)) throw std::invalid_argument("polynomial roots: output too small");
  SmallBuf<double> w(static_cast<std::size_t>(n) + 1);
  poly_bilinear_to(p, static_cast<std::size_t>(n), w.span());
  // p(-1) = 0 exactly lowers the degree in w; a leading coefficient at rounding level is the same.
  const PolyView wt = poly_trim_view(w.span(), 1e-14);
  const std::size_t nw = poly_roots_to(wt, z);
  for (std::size_t i = 0; i < nw; ++i) z[i] = (1.0 + z[i]) / (1.0 - z[i]);
  for (std::size_t i = nw; i < static_cast<std::size_t>(n); ++i) z[i] = Complex(-1.0, 0.0);
  const std::size_t count = static_cast<std::size_t>(n);
  for (std::size_t i = 0; i < count; ++i) {
    if (polish) poly_polish_root_z(p, z.first(count), i);
    else if (std::abs(z[i].imag()) <= 1e-14 * std::abs(z[i])) z[i].imag(0.0);
  }
  return count;
}

void poly_polish_root_z(PolyView p_in, std::span<Complex> z, std::size_t i) {
  const PolyView p = poly_trim_view(p_in, 0.0);
  // Newton's method on p itself, evaluated in double-double, taking a step only while it shrinks
  // |p| and stays well inside the distance to the nearest other root.
  double sep2 = HUGE_VAL;  // squared distance to the nearest other root
  for (std::size_t j = 0; j < z.size(); ++j)
    if (j != i) sep2 = std::min(sep2, std::norm(z[i] - z[j]));
  const double sep = std::sqrt(sep2);
  Complex v = poly_eval_accurate(p, z[i]);  // carried over from the accepted step
  for (int it = 0; it < 3; ++it) {
    Complex plain, d;
    poly_eval_d(p, z[i], plain, d);
    if (d == 0.0) break;
    const Complex step = v / d;
    if (!(std::abs(step) < 0.1 * sep)) break;
    const Complex next = z[i] - step;
    const Complex v_next = poly_eval_accurate(p, next);
    if (!(std::abs(v_next) < std::abs(v))) break;
    z[i] = next;
    v = v_next;
  }
  if (std::abs(z[i].imag()) <= 1e-14 * std::abs(z[i])) z[i].imag(0.0);
}

std::vector<Complex> poly_roots_z(const Poly& p) {
  std::vector<Complex> z(p.empty() ? 0 : p.size() - 1);
  z.resize(poly_roots_z_to(p, z));
  return z;
}

Poly poly_reflect_sign(const Poly& p) {
  Poly q = p;
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i)
    if ((n - 1 - i) % 2 == 1) q[i] = -q[i];
  return q;
}

}  // namespace piezo::lti
