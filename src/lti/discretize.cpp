#include "lti/discretize.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/LU>
#include <unsupported/Eigen/MatrixFunctions>
#include <fmt/format.h>

namespace piezo::lti {

Method parse_method(const std::string& name) {
  if (name == "tustin" || name == "bilinear") return Method::tustin;
  if (name == "zoh") return Method::zoh;
  if (name == "matched") return Method::matched;
  throw std::invalid_argument(
      fmt::format("unknown discretisation method '{}' (expected tustin, zoh or matched)", name));
}

std::string to_string(Method m) {
  switch (m) {
    case Method::tustin: return "tustin";
    case Method::zoh: return "zoh";
    case Method::matched: return "matched";
  }
  return "?";
}

HoldIntegrals hold_integrals(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double h, bool with_ramp) {
  const long n = A.rows(), m = B.cols();
  const long N = n + m + (with_ramp ? m : 0);
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(N, N);
  M.topLeftCorner(n, n) = A * h;
  M.block(0, n, n, m) = B * h;
  if (with_ramp) M.block(n, n + m, m, m).setIdentity();
  // Balance with powers of two (Parlett-Reinsch, exact in floating point): e^M = D e^{D^-1 M D} D^-1.
  // SI plant matrices mix entries from 1 to 1e8; unbalanced, the rounding of the large blocks
  // leaks into the small ones.
  Eigen::VectorXd dsc = Eigen::VectorXd::Ones(N);
  for (int sweep = 0; sweep < 20; ++sweep) {
    bool changed = false;
    for (long i = 0; i < N; ++i) {
      const double c = M.col(i).cwiseAbs().sum() - std::fabs(M(i, i));
      const double r = M.row(i).cwiseAbs().sum() - std::fabs(M(i, i));
      if (c == 0.0 || r == 0.0) continue;
      const int e = static_cast<int>(std::lround(0.5 * std::log2(r / c)));
      if (e == 0) continue;
      const double f = std::ldexp(1.0, e);
      M.col(i) *= f;
      M.row(i) /= f;
      dsc(i) *= f;
      changed = true;
    }
    if (!changed) break;
  }
  Eigen::MatrixXd E = M.exp();
  E = dsc.asDiagonal() * E * dsc.cwiseInverse().asDiagonal();
  HoldIntegrals r;
  r.phi = E.topLeftCorner(n, n);
  r.gamma = E.block(0, n, n, m);
  if (with_ramp) r.ramp = E.block(0, n + m, n, m);
  return r;
}

namespace {
void check_args(Domain d, double w0, double Ts, const C2dOptions& opt) {
  if (d != Domain::continuous) throw std::invalid_argument("c2d: the system is already discrete");
  if (!(Ts > 0.0) || !std::isfinite(Ts))
    throw std::invalid_argument(fmt::format("c2d: sample time must be > 0 s, got {} s", Ts));
  if (!(w0 > 0.0)) throw std::invalid_argument("c2d: frequency scale must be > 0");
  if (opt.prewarp_hz < 0.0 || !std::isfinite(opt.prewarp_hz) || opt.prewarp_hz >= 0.5 / Ts)
    throw std::invalid_argument(
        fmt::format("c2d: prewarp frequency must be in [0 Hz, {:g} Hz) (below Nyquist), got {:g} Hz", 0.5 / Ts, opt.prewarp_hz));
  if (!(opt.input_delay >= 0.0) || opt.input_delay > Ts * (1.0 + 1e-12))
    throw std::invalid_argument(
        fmt::format("c2d: input delay must be in [0, Ts] = [0 s, {:g} s], got {:g} s", Ts, opt.input_delay));
  if (opt.input_delay > 0.0 && opt.method != Method::zoh)
    throw std::invalid_argument(fmt::format(
        "c2d: a computation (input) delay of {:g} s needs the zoh method (modified z-transform); {} has no exact "
        "fractional delay",
        opt.input_delay, to_string(opt.method)));
}
}  // namespace

StateSpace c2d(const StateSpace& c, double Ts, const C2dOptions& opt) {
  check_args(c.domain, c.w0, Ts, opt);
  const long n = c.A.rows();
  const double h = c.w0 * Ts;  // step in scaled time
  StateSpace d;
  d.domain = Domain::discrete;
  d.Ts = Ts;
  d.w0 = 1.0;
  if (opt.method == Method::zoh) {
    const double hd = std::min(opt.input_delay, Ts) * c.w0;  // delay in scaled time
    if (hd <= 0.0) {
      const HoldIntegrals z = hold_integrals(c.A, c.B, h, false);
      d.A = z.phi;
      d.B = z.gamma;
      d.C = c.C;
      d.D = c.D;
      return d;
    }
    // Modified z-transform: u[k-1] holds over [0, tau), u[k] over [tau, Ts).
    const HoldIntegrals late = hold_integrals(c.A, c.B, h - hd, false);  // Ts - tau
    const HoldIntegrals early = hold_integrals(c.A, c.B, hd, false);     // tau
    d.A = Eigen::MatrixXd::Zero(n + 1, n + 1);
    d.A.topLeftCorner(n, n) = late.phi * early.phi;
    d.A.topRightCorner(n, 1) = late.phi * early.gamma;  // Gamma1
    d.B = Eigen::VectorXd::Zero(n + 1);
    d.B.head(n) = late.gamma;                           // Gamma0
    d.B(n) = 1.0;
    d.C = Eigen::RowVectorXd::Zero(n + 1);
    d.C.head(n) = c.C;
    d.D = c.D;
    return d;
  }
  if (opt.method != Method::tustin) throw std::invalid_argument("c2d: state-space path supports tustin and zoh");
  // Trapezoidal rule with half-step alpha; prewarping replaces h/2 by tan(wp Ts/2)/(wp/w0).
  double alpha = h / 2.0;
  if (opt.prewarp_hz > 0.0) {
    const double wp = 2.0 * M_PI * opt.prewarp_hz;
    alpha = std::tan(wp * Ts / 2.0) / (wp / c.w0);
  }
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(I - alpha * c.A);
  d.A = lu.solve(I + alpha * c.A);
  const Eigen::VectorXd MB = lu.solve(c.B);
  d.B = 2.0 * alpha * MB;
  d.C = c.C * lu.inverse();
  d.D = c.D + alpha * (c.C * MB)(0);
  return d;
}

Rational c2d_tf(const StateSpace& c, double Ts, const C2dOptions& opt) {
  if (opt.method == Method::matched) return c2d(to_rational(c), Ts, opt);
  return to_rational(c2d(c, Ts, opt));
}

Rational c2d(const Rational& c, double Ts, const C2dOptions& opt) {
  check_args(c.domain, c.w0, Ts, opt);
  c.validate("c2d");
  if (opt.method != Method::matched) return to_rational(c2d(to_state_space(c), Ts, opt));

  const Poly num = poly_trim(c.num, 0.0), den = poly_trim(c.den, 0.0);
  const auto zs = poly_roots(num);
  const auto ps = poly_roots(den);
  const double h = c.w0 * Ts;
  std::vector<Complex> zz, pz;
  for (const auto& z : zs) zz.push_back(std::exp(z * h));
  for (const auto& p : ps) pz.push_back(std::exp(p * h));
  const int rel = static_cast<int>(ps.size()) - static_cast<int>(zs.size());
  for (int i = 0; i + 1 < rel; ++i) zz.emplace_back(-1.0, 0.0);
  Rational d;
  d.domain = Domain::discrete;
  d.Ts = Ts;
  d.num = poly_from_roots(zz);
  d.den = poly_from_roots(pz);
  if (poly_degree(num) < 0) {
    d.num = {0.0};
    return d;
  }
  // Low-frequency gain: lim s^k G(s) = lim ((z-1)/Ts)^k G(z), k = integrators (poles at s = 0)
  // minus differentiators. Evaluate both without the factors at DC.
  auto strip = [](std::vector<Complex> r, Complex at, double tol, int& count) {
    std::vector<Complex> kept;
    for (const auto& x : r) {
      if (std::abs(x - at) <= tol) ++count;
      else kept.push_back(x);
    }
    return kept;
  };
  int kc = 0, kz = 0, kd = 0, kzd = 0;
  const auto ps_rest = strip(ps, 0.0, 1e-12, kc);
  const auto zs_rest = strip(zs, 0.0, 1e-12, kz);
  const auto pz_rest = strip(pz, 1.0, 1e-12 * h + 1e-15, kd);
  const auto zz_rest = strip(zz, 1.0, 1e-12 * h + 1e-15, kzd);
  auto prod_minus = [](const std::vector<Complex>& r, Complex x) {
    Complex v = 1.0;
    for (const auto& q : r) v *= (x - q);
    return v;
  };
  // Continuous: G(sigma) = (num[0]/den[0]) prod(sigma - z)/prod(sigma - p); s = w0 sigma.
  const int k = kc - kz;
  const Complex gc = (num[0] / den[0]) * prod_minus(zs_rest, 0.0) / prod_minus(ps_rest, 0.0) * std::pow(c.w0, k);
  // Discrete: prod(z - zz)/prod(z - pz) with (z-1)^k removed, times Ts^-k for the same asymptote.
  const Complex gd = prod_minus(zz_rest, 1.0) / prod_minus(pz_rest, 1.0) * std::pow(Ts, -k);
  const double K = (gc / gd).real();
  for (auto& x : d.num) x *= K;
  return d;
}

Rational d2c_tustin(const Rational& d, double w0) {
  if (d.domain != Domain::discrete) throw std::invalid_argument("d2c: the system is already continuous");
  d.validate("d2c");
  if (!(w0 > 0.0)) throw std::invalid_argument("d2c: frequency scale must be > 0");
  const Poly num = poly_trim(d.num, 0.0), den = poly_trim(d.den, 0.0);
  const std::size_t n = den.size() - 1;
  // (1-w)^n p((1+w)/(1-w)) with w = s Ts/2 = c sigma, c = w0 Ts/2.
  Poly nw = poly_bilinear(num, n), dw = poly_bilinear(den, n);
  if (poly_degree(poly_trim(dw, 1e-14)) < static_cast<int>(n))
    throw std::invalid_argument("d2c: a pole at z = -1 has no continuous (Tustin) equivalent");
  const double c = w0 * d.Ts / 2.0;
  double ck = 1.0;
  for (std::size_t k = 0; k <= n; ++k, ck *= c) {  // coefficient of w^k sits at index n - k
    nw[n - k] *= ck;
    dw[n - k] *= ck;
  }
  Rational r;
  r.domain = Domain::continuous;
  r.w0 = w0;
  r.num = poly_trim(nw, 0.0);
  r.den = dw;
  return r;
}

}  // namespace piezo::lti
