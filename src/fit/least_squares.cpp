#include "fit/least_squares.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <numeric>
#include <set>
#include <stdexcept>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "batch/random.hpp"
#include "solvers/nlopt_driver.hpp"

namespace piezo::fit {

namespace {

/// Integrated autocorrelation time of r[0..n) in samples, tau = 1 + 2 sum_{l=1}^{W} rho(l), with
/// Sokal's window: the smallest W >= 5 tau(W) (capped at n / 2), stored in *window. Never below 1.
double correlation_time(const double* r, std::size_t n, std::size_t* window = nullptr) {
  if (window) *window = 0;
  if (n < 4) return 1.0;
  double mean = 0;
  for (std::size_t k = 0; k < n; ++k) mean += r[k];
  mean /= static_cast<double>(n);
  std::vector<double> c(n);
  double c0 = 0;
  for (std::size_t k = 0; k < n; ++k) {
    c[k] = r[k] - mean;
    c0 += c[k] * c[k];
  }
  if (!(c0 > 0)) return 1.0;
  double tau = 1.0;
  const std::size_t w_max = n / 2;
  for (std::size_t l = 1; l <= w_max; ++l) {
    double s = 0;
    for (std::size_t k = 0; k + l < n; ++k) s += c[k] * c[k + l];
    tau += 2.0 * s / c0;
    if (window) *window = l;
    if (static_cast<double>(l) >= 5.0 * tau) break;
  }
  return std::max(tau, 1.0);
}

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---------------------------------------------------------------------------------------------
// Sobol sequence (Bratley-Fox/Joe-Kuo construction, direction numbers of new-joe-kuo-6.21201,
// dimensions 2..31; dimension 1 is van der Corput in base 2).
struct JoeKuoRow {
  int s;
  unsigned a;
  std::array<unsigned, 7> m;
};
constexpr std::array<JoeKuoRow, 30> kJoeKuo{{
    {1, 0, {1}},
    {2, 1, {1, 3}},
    {3, 1, {1, 3, 1}},
    {3, 2, {1, 1, 1}},
    {4, 1, {1, 1, 3, 3}},
    {4, 4, {1, 3, 5, 13}},
    {5, 2, {1, 1, 5, 5, 17}},
    {5, 4, {1, 1, 5, 5, 5}},
    {5, 7, {1, 1, 7, 11, 19}},
    {5, 11, {1, 1, 5, 1, 1}},
    {5, 13, {1, 1, 1, 3, 11}},
    {5, 14, {1, 3, 5, 5, 31}},
    {6, 1, {1, 3, 3, 9, 7, 49}},
    {6, 13, {1, 1, 1, 15, 21, 21}},
    {6, 16, {1, 3, 1, 13, 27, 49}},
    {6, 19, {1, 1, 1, 15, 7, 5}},
    {6, 22, {1, 3, 1, 15, 13, 25}},
    {6, 25, {1, 1, 5, 5, 19, 61}},
    {7, 1, {1, 3, 7, 11, 23, 15, 103}},
    {7, 4, {1, 3, 7, 13, 13, 15, 69}},
    {7, 7, {1, 1, 3, 13, 7, 35, 63}},
    {7, 8, {1, 3, 5, 9, 1, 25, 53}},
    {7, 14, {1, 3, 1, 13, 9, 35, 107}},
    {7, 19, {1, 3, 1, 5, 27, 61, 31}},
    {7, 21, {1, 1, 5, 11, 19, 41, 61}},
    {7, 28, {1, 3, 5, 3, 3, 13, 69}},
    {7, 31, {1, 1, 7, 13, 1, 19, 1}},
    {7, 32, {1, 3, 7, 5, 13, 19, 59}},
    {7, 37, {1, 1, 3, 9, 25, 29, 41}},
    {7, 41, {1, 3, 5, 13, 23, 1, 55}},
}};
constexpr int kSobolBits = 32;
constexpr int kSobolMaxDim = 1 + static_cast<int>(kJoeKuo.size());

// ---------------------------------------------------------------------------------------------
// Parameter transform: theta <-> u (log or linear) <-> z in [0, 1].
struct Transform {
  double lower, upper;  // theta bounds
  double ulo, uhi;      // transformed bounds
  bool log;
  double theta(double z) const {
    if (z <= 0.0) return lower;  // bounds exactly, not exp(log(bound))
    if (z >= 1.0) return upper;
    const double u = ulo + z * (uhi - ulo);
    return std::clamp(log ? std::exp(u) : u, lower, upper);
  }
  double z(double theta) const {
    const double u = log ? std::log(theta) : theta;
    return std::clamp((u - ulo) / (uhi - ulo), 0.0, 1.0);
  }
  // d theta / d z
  double dtheta_dz(double z) const { return log ? theta(z) * (uhi - ulo) : (uhi - ulo); }
};

// Evaluates the callback, counts, and turns failures into a fixed large cost.
class Evaluator {
 public:
  Evaluator(const Problem& p, const Options& o) : prob_(p), opt_(o) {
    for (const auto& q : p.parameters) {
      const bool lg = q.scale == Scale::log || (q.scale == Scale::automatic && q.lower > 0);
      tr_.push_back({q.lower, q.upper, lg ? std::log(q.lower) : q.lower, lg ? std::log(q.upper) : q.upper, lg});
    }
    theta_.resize(p.parameters.size());
    r_.resize(p.num_residuals + p.priors.size());
  }
  std::size_t p() const { return tr_.size(); }
  /// Residuals the optimisers see: the data's, then one per prior.
  std::size_t n() const { return r_.size(); }
  std::size_t n_data() const { return prob_.num_residuals; }
  const std::vector<Transform>& transforms() const { return tr_; }

  /// Residuals at theta into r; false on failure. Counts one evaluation.
  bool residuals(const double* theta, double* r, long& counter) {
    ++counter;
    bool ok = prob_.residuals(theta, r);
    for (std::size_t i = 0; i < prob_.priors.size(); ++i) {
      const Prior& q = prob_.priors[i];
      r[prob_.num_residuals + i] = (theta[q.parameter] - q.mean) / q.sigma;
    }
    if (ok) {
      for (std::size_t i = 0; i < n(); ++i)
        if (!std::isfinite(r[i])) { ok = false; break; }
    }
    if (!ok) ++failed;
    return ok;
  }
  void to_theta(const double* z, double* theta) const {
    for (std::size_t j = 0; j < p(); ++j) theta[j] = tr_[j].theta(z[j]);
  }
  /// Cost 1/2 sum r^2 at a transformed point (failure_cost when it cannot be evaluated).
  double cost_z(const double* z, long& counter) {
    to_theta(z, theta_.data());
    return cost_theta(theta_.data(), counter);
  }
  double cost_theta(const double* theta, long& counter) {
    if (!residuals(theta, r_.data(), counter)) return opt_.failure_cost;
    double s = 0;
    for (double v : r_) s += v * v;
    return std::isfinite(s) ? 0.5 * s : opt_.failure_cost;
  }
  long failed = 0;

 private:
  const Problem& prob_;
  const Options& opt_;
  std::vector<Transform> tr_;
  std::vector<double> theta_, r_;
};

struct LocalResult {
  std::vector<double> z;
  double cost = kInf;
  nlopt::result code = nlopt::FAILURE;
  std::string error;  // NLopt's own failure, if any
};

/// Bounded derivative-free local run in z space: the best point seen (NLopt may stop with
/// roundoff_limited after having seen a better point than the one it returns).
LocalResult bobyqa(Evaluator& ev, const std::vector<double>& z0, double xtol, double initial_step, int max_evals,
                   long& counter) {
  const std::size_t p = ev.p();
  solvers::MinimizeOptions o;
  // BOBYQA needs at least two variables; one-parameter problems use Subplex.
  o.algorithm = p >= 2 ? nlopt::LN_BOBYQA : nlopt::LN_SBPLX;
  o.lower.assign(p, 0.0);
  o.upper.assign(p, 1.0);
  o.xtol_abs = xtol;
  o.ftol_rel = 0.0;
  o.max_evaluations = max_evals;
  o.initial_step.resize(p);
  for (std::size_t j = 0; j < p; ++j) {
    // The initial trust region must fit into the box around z0.
    const double room = std::max(z0[j], 1.0 - z0[j]);
    o.initial_step[j] = std::min(initial_step, 0.5 * room);
  }
  const solvers::MinimizeResult m =
      solvers::minimize([&](const double* z) { return ev.cost_z(z, counter); }, z0, o);
  LocalResult res;
  res.code = m.code;
  if (m.code == nlopt::FAILURE) res.error = m.stop;
  res.z = m.best;
  res.cost = m.best_f;
  return res;
}

using solvers::nlopt_result_text;

/// Central-difference Jacobian d r / d theta (n x p). A parameter too close to a bound for a
/// central step uses the one-sided second-order formula towards the inside. Returns false when
/// the callback fails at one of the points.
bool jacobian_theta(Evaluator& ev, const Options& o, const std::vector<double>& theta, Eigen::MatrixXd& J,
                    long& counter) {
  const std::size_t n = ev.n(), p = ev.p();
  J.resize(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(p));
  std::vector<double> th = theta, r1(n), r2(n), r0;
  bool have_r0 = false;
  for (std::size_t j = 0; j < p; ++j) {
    const auto& t = ev.transforms()[j];
    const double h = o.jacobian_relative_step * std::max(std::abs(theta[j]), 1e-3 * (t.upper - t.lower));
    const bool up_ok = theta[j] + h <= t.upper, down_ok = theta[j] - h >= t.lower;
    const auto col = static_cast<Eigen::Index>(j);
    if (up_ok && down_ok) {
      th[j] = theta[j] + h;
      if (!ev.residuals(th.data(), r1.data(), counter)) return false;
      th[j] = theta[j] - h;
      if (!ev.residuals(th.data(), r2.data(), counter)) return false;
      const double dh = (theta[j] + h) - (theta[j] - h);
      for (std::size_t i = 0; i < n; ++i) J(static_cast<Eigen::Index>(i), col) = (r1[i] - r2[i]) / dh;
    } else {
      if (!have_r0) {
        r0.resize(n);
        th[j] = theta[j];
        if (!ev.residuals(th.data(), r0.data(), counter)) return false;
        have_r0 = true;
      }
      const double s = up_ok ? h : -h;  // step into the box
      th[j] = theta[j] + s;
      if (!ev.residuals(th.data(), r1.data(), counter)) return false;
      th[j] = theta[j] + 2 * s;
      if (!ev.residuals(th.data(), r2.data(), counter)) return false;
      for (std::size_t i = 0; i < n; ++i)
        J(static_cast<Eigen::Index>(i), col) = (-3 * r0[i] + 4 * r1[i] - r2[i]) / (2 * s);
    }
    th[j] = theta[j];
  }
  return true;
}

struct PolishResult {
  std::vector<double> z;
  double cost = 0;
  bool converged = false;
  int iterations = 0;
  bool evaluation_failed = false;  // stopped because the model failed at or next to the point
  std::string message;
};

/// Levenberg-Marquardt in z space, projected onto [0, 1]^p, Nielsen's damping update. Each
/// iteration: a central-difference Jacobian (2p evaluations) and one trial per damping change.
PolishResult polish(Evaluator& ev, const Options& o, std::vector<double> z, double cost, long& counter) {
  const std::size_t n = ev.n(), p = ev.p();
  const auto N = static_cast<Eigen::Index>(n), P = static_cast<Eigen::Index>(p);
  PolishResult out;
  out.z = z;
  out.cost = cost;
  std::vector<double> theta(p), trial(p), r(n);
  Eigen::MatrixXd Jt, Jz(N, P);
  Eigen::VectorXd rv(N);
  double lambda = 1e-6, nu = 2.0;
  auto eval_r = [&](const std::vector<double>& zz, double& c) {
    ev.to_theta(zz.data(), theta.data());
    if (!ev.residuals(theta.data(), r.data(), counter)) return false;
    double s = 0;
    for (double v : r) s += v * v;
    c = 0.5 * s;
    return std::isfinite(c);
  };
  double c0;
  if (!eval_r(z, c0)) {
    out.message = "polish: the model cannot be evaluated at the refined point";
    out.evaluation_failed = true;
    return out;
  }
  for (std::size_t i = 0; i < n; ++i) rv(static_cast<Eigen::Index>(i)) = r[i];
  cost = c0;
  for (int it = 0; it < o.polish_max_iterations; ++it) {
    out.iterations = it + 1;
    ev.to_theta(z.data(), theta.data());
    if (!jacobian_theta(ev, o, theta, Jt, counter)) {
      out.message = "polish: the model cannot be evaluated next to the point (Jacobian)";
      out.evaluation_failed = true;
      break;
    }
    for (std::size_t j = 0; j < p; ++j) Jz.col(static_cast<Eigen::Index>(j)) = Jt.col(static_cast<Eigen::Index>(j)) * ev.transforms()[j].dtheta_dz(z[j]);
    const Eigen::MatrixXd A = Jz.transpose() * Jz;
    const Eigen::VectorXd g = Jz.transpose() * rv;
    if (g.lpNorm<Eigen::Infinity>() <= 1e-300) {
      out.converged = true;
      out.message = "polish: gradient is zero";
      break;
    }
    bool accepted = false, done = false;
    // Rounding level of the cost: a change below it cannot be resolved, so a step that does not
    // raise the cost beyond it is taken (near the optimum the Gauss-Newton step is the only
    // information left), and the iteration stops once the predicted gain falls below it.
    const double noise = 8.0 * std::numeric_limits<double>::epsilon() * std::max(cost, 1e-300);
    // Active set: a coordinate on its bound whose descent direction points out of the box is
    // held there, and the step is solved for the others (a projected full step would spoil
    // their Gauss-Newton direction and stall the iteration in a flat valley).
    std::vector<bool> held(p, false);
    for (std::size_t j = 0; j < p; ++j) {
      const double gj = g(static_cast<Eigen::Index>(j));
      held[j] = (z[j] <= 0.0 && gj > 0) || (z[j] >= 1.0 && gj < 0);
    }
    for (int k = 0; k < 40 && !accepted; ++k) {
      Eigen::MatrixXd M = A;
      Eigen::VectorXd rhs = -g;
      for (Eigen::Index j = 0; j < P; ++j) M(j, j) += lambda * std::max(A(j, j), 1e-30);
      for (Eigen::Index j = 0; j < P; ++j) {
        if (!held[static_cast<std::size_t>(j)]) continue;
        M.row(j).setZero();
        M.col(j).setZero();
        M(j, j) = 1.0;
        rhs(j) = 0.0;
      }
      Eigen::VectorXd dz = M.ldlt().solve(rhs);
      double step = 0;
      for (std::size_t j = 0; j < p; ++j) {
        trial[j] = std::clamp(z[j] + dz(static_cast<Eigen::Index>(j)), 0.0, 1.0);
        dz(static_cast<Eigen::Index>(j)) = trial[j] - z[j];
        step = std::max(step, std::abs(dz(static_cast<Eigen::Index>(j))));
      }
      const double predicted = -(g.dot(dz) + 0.5 * dz.dot(A * dz));
      double ct;
      const bool ok = eval_r(trial, ct);
      if (ok && ct <= cost + noise) {
        z = trial;
        for (std::size_t i = 0; i < n; ++i) rv(static_cast<Eigen::Index>(i)) = r[i];
        cost = ct;
        lambda = std::max(lambda / 3.0, 1e-12);
        nu = 2.0;
        accepted = true;
        if (predicted <= noise || step <= o.polish_tolerance) done = true;
      } else {
        lambda *= nu;
        nu *= 2.0;
        if (lambda > 1e16) break;
      }
    }
    if (!accepted) {
      // No descent step exists at machine precision: the point is a (bounded) minimum.
      out.converged = true;
      out.message = "polish: no further decrease at machine precision";
      break;
    }
    if (done) {
      out.converged = true;
      out.message = "polish: predicted decrease below the rounding level of the cost";
      break;
    }
  }
  if (out.message.empty()) out.message = "polish: iteration limit reached";
  out.z = z;
  out.cost = cost;
  return out;
}

}  // namespace

// -----------------------------------------------------------------------------------------------

void Problem::validate() const {
  if (parameters.empty()) throw std::invalid_argument("least squares: no parameters to estimate");
  std::set<std::string> names;
  for (const auto& q : parameters) {
    if (q.name.empty()) throw std::invalid_argument("least squares: a parameter has no name");
    if (!names.insert(q.name).second) throw std::invalid_argument(fmt::format("least squares: parameter {} is given twice", q.name));
    if (!std::isfinite(q.lower) || !std::isfinite(q.upper) || !(q.lower < q.upper))
      throw std::invalid_argument(fmt::format("least squares: parameter {} needs finite bounds lower < upper (got {} .. {})", q.name, q.lower, q.upper));
    if (!std::isfinite(q.start) || q.start < q.lower || q.start > q.upper)
      throw std::invalid_argument(fmt::format("least squares: start {} of parameter {} is outside its bounds {} .. {}", q.start, q.name, q.lower, q.upper));
    if (q.scale == Scale::log && !(q.lower > 0))
      throw std::invalid_argument(fmt::format("least squares: parameter {} is on a log scale but its lower bound {} is not > 0", q.name, q.lower));
  }
  std::set<std::size_t> with_prior;
  for (const auto& q : priors) {
    if (q.parameter >= parameters.size())
      throw std::invalid_argument(fmt::format("least squares: a prior names parameter {} of {}", q.parameter + 1, parameters.size()));
    const std::string& name = parameters[q.parameter].name;
    if (!with_prior.insert(q.parameter).second)
      throw std::invalid_argument(fmt::format("least squares: parameter {} has two priors", name));
    if (!std::isfinite(q.mean) || !(q.sigma > 0) || !std::isfinite(q.sigma))
      throw std::invalid_argument(fmt::format("least squares: the prior of {} needs a finite mean and a finite sigma > 0 (got {} +- {})", name, q.mean, q.sigma));
  }
  if (num_residuals == 0) throw std::invalid_argument("least squares: no residuals");
  if (!residuals) throw std::invalid_argument("least squares: no residual function");
  for (const auto& b : blocks) {
    if (b.measured.empty()) throw std::invalid_argument(fmt::format("least squares: residual block {} has no data", b.name));
    if (b.begin + b.measured.size() > num_residuals)
      throw std::invalid_argument(fmt::format("least squares: residual block {} ({} .. {}) exceeds the {} residuals", b.name, b.begin, b.begin + b.measured.size(), num_residuals));
    if (b.sigma.size() != 1 && b.sigma.size() != b.measured.size())
      throw std::invalid_argument(fmt::format("least squares: residual block {} needs 1 or {} sigma values, got {}", b.name, b.measured.size(), b.sigma.size()));
    for (double s : b.sigma)
      if (!(s > 0) || !std::isfinite(s)) throw std::invalid_argument(fmt::format("least squares: residual block {} has a sigma that is not > 0", b.name));
    for (double y : b.measured)
      if (!std::isfinite(y)) throw std::invalid_argument(fmt::format("least squares: residual block {} has non-finite data", b.name));
  }
}

void Options::validate() const {
  auto bad = [](const char* what, auto v) { throw std::invalid_argument(fmt::format("least squares options: {} = {} is not allowed", what, v)); };
  if (global_samples < 0) bad("global_samples", global_samples);
  if (global_starts < 0) bad("global_starts", global_starts);
  if (global_max_evaluations < 0) bad("global_max_evaluations", global_max_evaluations);
  if (!(global_xtol > 0 && global_xtol < 1)) bad("global_xtol", global_xtol);
  if (!(refine_xtol > 0 && refine_xtol < 1)) bad("refine_xtol", refine_xtol);
  if (refine_max_evaluations < 0) bad("refine_max_evaluations", refine_max_evaluations);
  if (polish_max_iterations < 0) bad("polish_max_iterations", polish_max_iterations);
  if (!(polish_tolerance > 0 && polish_tolerance < 1)) bad("polish_tolerance", polish_tolerance);
  if (!(jacobian_relative_step > 0 && jacobian_relative_step < 0.1)) bad("jacobian_relative_step", jacobian_relative_step);
  if (!(correlation_threshold > 0 && correlation_threshold <= 1)) bad("correlation_threshold", correlation_threshold);
  if (!(bound_tolerance >= 0 && bound_tolerance < 0.5)) bad("bound_tolerance", bound_tolerance);
  if (!(failure_cost > 0) || !std::isfinite(failure_cost)) bad("failure_cost", failure_cost);
}

std::vector<double> sobol_points(int dim, int count, std::uint64_t seed) {
  if (dim < 1 || dim > kSobolMaxDim)
    throw std::invalid_argument(fmt::format("sobol: {} dimensions requested, 1 .. {} supported", dim, kSobolMaxDim));
  if (count < 0) throw std::invalid_argument("sobol: negative point count");
  // Direction numbers v[d][k], left-justified in 32 bits.
  std::vector<std::array<std::uint32_t, kSobolBits>> v(static_cast<std::size_t>(dim));
  for (int k = 0; k < kSobolBits; ++k) v[0][static_cast<std::size_t>(k)] = 1u << (kSobolBits - 1 - k);
  for (int d = 1; d < dim; ++d) {
    const auto& row = kJoeKuo[static_cast<std::size_t>(d - 1)];
    auto& vd = v[static_cast<std::size_t>(d)];
    for (int k = 0; k < row.s; ++k) vd[static_cast<std::size_t>(k)] = row.m[static_cast<std::size_t>(k)] << (kSobolBits - 1 - k);
    for (int k = row.s; k < kSobolBits; ++k) {
      std::uint32_t x = vd[static_cast<std::size_t>(k - row.s)];
      x ^= x >> row.s;
      for (int j = 1; j < row.s; ++j)
        if ((row.a >> (row.s - 1 - j)) & 1u) x ^= vd[static_cast<std::size_t>(k - j)];
      vd[static_cast<std::size_t>(k)] = x;
    }
  }
  std::vector<std::uint32_t> shift(static_cast<std::size_t>(dim), 0u);
  if (seed != 0) {
    batch::SplitMix64 sm(seed);
    for (auto& s : shift) s = static_cast<std::uint32_t>(sm.next() >> 32);
  }
  std::vector<double> out(static_cast<std::size_t>(dim) * static_cast<std::size_t>(count));
  std::vector<std::uint32_t> x(static_cast<std::size_t>(dim), 0u);
  for (int i = 0; i < count; ++i) {
    // Gray-code order: point i+1 differs from point i in the direction of the lowest zero bit of i.
    const auto idx = static_cast<std::uint32_t>(i);
    const int c = std::countr_one(idx);
    for (int d = 0; d < dim; ++d) {
      x[static_cast<std::size_t>(d)] ^= v[static_cast<std::size_t>(d)][static_cast<std::size_t>(c)];
      out[static_cast<std::size_t>(i) * static_cast<std::size_t>(dim) + static_cast<std::size_t>(d)] =
          static_cast<double>(x[static_cast<std::size_t>(d)] ^ shift[static_cast<std::size_t>(d)]) * 0x1p-32;
    }
  }
  return out;
}

double nrmse_fit_percent(const std::vector<double>& measured, const std::vector<double>& fitted) {
  if (measured.size() != fitted.size())
    throw std::invalid_argument(fmt::format("nrmse: {} measured and {} fitted samples", measured.size(), fitted.size()));
  if (measured.empty()) throw std::invalid_argument("nrmse: no samples");
  const double mean = std::accumulate(measured.begin(), measured.end(), 0.0) / static_cast<double>(measured.size());
  double num = 0, den = 0;
  for (std::size_t i = 0; i < measured.size(); ++i) {
    num += (measured[i] - fitted[i]) * (measured[i] - fitted[i]);
    den += (measured[i] - mean) * (measured[i] - mean);
  }
  if (!(den > 0)) throw std::invalid_argument("nrmse: the measured data are constant");
  return 100.0 * (1.0 - std::sqrt(num / den));
}

namespace {

/// Stage 1, the global search: Sobol samples of the transformed box, loose BOBYQA runs from the
/// start point and the best distinct samples. Lowers (z_best, c_best) to the best point found.
// Why this and not GN_MLSL_LDS / GN_CRS2_LM / GN_ISRES: the low-discrepancy samples cover the box
// evenly in log space, their number is fixed in advance (a known evaluation budget), the result
// depends on no global random state (NLopt's stochastic methods share one process-wide seed),
// each stage's evaluations are counted, and a start point from a preset is always one of the
// local starts. The local runs from several distinct good samples handle the several valleys a
// damped oscillation's frequency produces.
void global_stage(Evaluator& ev, const Options& options, const std::vector<double>& z_start, double initial_cost,
                  Evaluations& E, std::vector<double>& z_best, double& c_best) {
  const std::size_t p = ev.p();
  const int pi = static_cast<int>(p);
  if (pi > kSobolMaxDim)
    throw std::invalid_argument(fmt::format("least squares: the global stage supports at most {} parameters, got {}", kSobolMaxDim, pi));
  const int ns = options.global_samples > 0 ? options.global_samples : std::max(128, 64 * pi);
  const auto pts = sobol_points(pi, ns, options.seed);
  std::vector<std::pair<double, int>> ranked;  // (cost, index); index -1 = start point
  ranked.emplace_back(initial_cost, -1);
  for (int i = 0; i < ns; ++i) ranked.emplace_back(ev.cost_z(&pts[static_cast<std::size_t>(i) * p], E.global_samples), i);
  std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  auto point = [&](int idx) {
    return idx < 0 ? z_start : std::vector<double>(pts.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(idx) * p),
                                                   pts.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(idx + 1) * p));
  };
  std::vector<std::vector<double>> starts{z_start};
  for (const auto& [c, idx] : ranked) {
    if (static_cast<int>(starts.size()) > options.global_starts) break;
    if (idx < 0 || c >= options.failure_cost) continue;
    auto z = point(idx);
    bool distinct = true;
    for (const auto& s : starts) {
      double d = 0;
      for (std::size_t j = 0; j < p; ++j) d = std::max(d, std::abs(s[j] - z[j]));
      if (d < 0.02) distinct = false;
    }
    if (distinct) starts.push_back(std::move(z));
  }
  const int max_local = options.global_max_evaluations > 0 ? options.global_max_evaluations : 100 * (pi + 1);
  for (const auto& s : starts) {
    const auto res = bobyqa(ev, s, options.global_xtol, 0.1, max_local, E.global_local);
    if (res.cost < c_best) {
      c_best = res.cost;
      z_best = res.z;
    }
  }
}

/// Stage 2, the refinement: BOBYQA with tight tolerances from the best point. Sets the verdict
/// and the message of the summary from how it stopped.
void refine_stage(Evaluator& ev, const Options& options, Summary& S, std::vector<double>& z_best, double& c_best) {
  const int pi = static_cast<int>(ev.p());
  auto& E = S.evaluations;
  const int max_refine = options.refine_max_evaluations > 0 ? options.refine_max_evaluations : 500 * (pi + 1);
  const auto ref = bobyqa(ev, z_best, options.refine_xtol, 1e-3, max_refine, E.refine);
  if (ref.cost <= c_best) {
    c_best = ref.cost;
    z_best = ref.z;
  }
  const bool met = (ref.code == nlopt::XTOL_REACHED || ref.code == nlopt::FTOL_REACHED || ref.code == nlopt::SUCCESS ||
                    ref.code == nlopt::ROUNDOFF_LIMITED) &&
                   c_best < options.failure_cost;
  S.termination = met ? solvers::Termination::converged : solvers::Termination::no_convergence;
  S.message = "refine (BOBYQA): " + nlopt_result_text(ref.code) + (ref.error.empty() ? "" : " (" + ref.error + ")");
}

/// Stage 3, the Levenberg-Marquardt polish of the refined point.
void polish_stage(Evaluator& ev, const Options& options, Summary& S, std::vector<double>& z_best, double& c_best) {
  if (!(options.polish && options.polish_max_iterations > 0 && c_best < options.failure_cost)) return;
  auto& E = S.evaluations;
  const auto pol = polish(ev, options, z_best, c_best, E.polish);
  // The polish may end a rounding error above the refined cost: its point is then the better
  // one (it solved the normal equations; the cost cannot tell the two apart).
  if (pol.cost <= c_best * (1.0 + 8.0 * std::numeric_limits<double>::epsilon())) {
    c_best = pol.cost;
    z_best = pol.z;
  }
  // A polish the model could not support leaves the refinement's verdict standing.
  if (!pol.evaluation_failed)
    S.termination = pol.converged ? solvers::Termination::converged : solvers::Termination::no_convergence;
  S.message += fmt::format("; {} after {} iterations", pol.message, pol.iterations);
}

/// The residuals, sums of squares and cost at z (the optimum); false when the model fails there.
bool residuals_at(Evaluator& ev, const Options& options, const std::vector<double>& z_best, std::size_t n, Summary& S) {
  auto& E = S.evaluations;
  const std::size_t p = ev.p();
  S.theta.resize(p);
  ev.to_theta(z_best.data(), S.theta.data());
  S.residuals.assign(ev.n(), kNaN);
  long dummy_counter = 0;
  const bool ok_final = ev.residuals(S.theta.data(), S.residuals.data(), dummy_counter);
  E.jacobian += dummy_counter;
  S.ssr = 0;
  S.prior_ssr = 0;
  for (std::size_t i = 0; i < ev.n(); ++i) (i < n ? S.ssr : S.prior_ssr) += S.residuals[i] * S.residuals[i];
  S.residuals.resize(n);
  S.cost = ok_final ? 0.5 * (S.ssr + S.prior_ssr) : options.failure_cost;
  return ok_final;
}

/// Stage 4, the covariance at the optimum (in the manner of Ceres' Covariance): independent
/// residuals, Newey-West over blocks with the rounding error of quantised readings, and the
/// priors' information; fills the summary's covariance, correlation and condition number.
Covariance covariance_stage(Evaluator& ev, const Problem& problem, const Options& options, bool ok_final, Summary& S) {
  auto& E = S.evaluations;
  const std::size_t p = ev.p(), n = ev.n_data();
  Covariance out;
  std::vector<double>& se = out.std_error;
  bool& have_cov = out.available;
  std::vector<double>& taus = out.correlation_time;
  const auto P = static_cast<Eigen::Index>(p);
  S.covariance = Eigen::MatrixXd::Constant(P, P, kNaN);
  S.correlation = Eigen::MatrixXd::Constant(P, P, kNaN);
  S.covariance_data = S.covariance;
  S.correlation_data = S.correlation;
  S.residual_variance = n > p ? S.ssr / static_cast<double>(n - p) : kNaN;
  se.assign(p, kInf);
  taus.assign(problem.blocks.size(), 1.0);
  if (ok_final && jacobian_theta(ev, options, S.theta, S.jacobian, E.jacobian)) {
    S.jacobian.conservativeResize(static_cast<Eigen::Index>(n), P);  // the data's rows: the priors enter below
    // SVD of the column-equilibrated Jacobian: J = Jn D with unit-norm columns of Jn.
    Eigen::VectorXd d = S.jacobian.colwise().norm().transpose();
    Eigen::MatrixXd Jn = S.jacobian;
    for (Eigen::Index j = 0; j < P; ++j) Jn.col(j) /= (d(j) > 0 ? d(j) : 1.0);
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(Jn, Eigen::ComputeThinV);
    const Eigen::VectorXd sv = svd.singularValues();
    const double smax = sv(0), smin = sv(P - 1);
    S.condition_number = smin > 0 ? smax / smin : kInf;
    if (n > p && smax > 0 && d.minCoeff() > 0) {
      // (J^T J)^-1 = D^-1 V S^-2 V^T D^-1; a zero singular value is floored at eps * smax so
      // the near-null direction still dominates the correlations (and the warnings say why).
      const double floor = std::numeric_limits<double>::epsilon() * smax;
      Eigen::VectorXd inv2(P);
      for (Eigen::Index j = 0; j < P; ++j) inv2(j) = 1.0 / std::pow(std::max(sv(j), floor), 2);
      const Eigen::MatrixXd V = svd.matrixV();
      const Eigen::MatrixXd Ainv = V * inv2.asDiagonal() * V.transpose();  // (Jn^T Jn)^-1
      Eigen::MatrixXd Cn = S.residual_variance * Ainv;                      // independent residuals
      // (Not for a rank-deficient Jacobian: its covariance is not meaningful either way.)
      if (options.correlated_residuals && !problem.blocks.empty() && smin > 1e-8 * smax) {
        // Newey-West: Cov = A^-1 S A^-1, S = sum over blocks of the Bartlett-weighted long-run
        // covariance of the scores g_k = Jn_k r_k (zero-mean at the optimum: J^T r = 0), so
        // errors that are correlated in time (coarse quantisation, unmodelled dynamics) count
        // as fewer independent samples, where they occur. Residuals outside every block count
        // as independent. The standard error is never below the independent one.
        Eigen::MatrixXd Sl = Eigen::MatrixXd::Zero(P, P), Sq = Eigen::MatrixXd::Zero(P, P);
        std::vector<bool> in_block(n, false);
        for (std::size_t ib = 0; ib < problem.blocks.size(); ++ib) {
          const auto& b = problem.blocks[ib];
          const auto b0 = static_cast<Eigen::Index>(b.begin), nb = static_cast<Eigen::Index>(b.measured.size());
          // Scores summed over each run of equal readings: the error of a quantised reading
          // that does not change is one unknown rounding error, not independent draws (a
          // cluster-robust sum, Liang-Zeger); an unquantised channel has runs of one sample.
          Eigen::Index runs = 0;
          for (Eigen::Index k = 0; k < nb; ++k)
            runs += k == 0 || b.measured[static_cast<std::size_t>(k)] != b.measured[static_cast<std::size_t>(k - 1)];
          Eigen::MatrixXd G = Eigen::MatrixXd::Zero(runs, P), U = Eigen::MatrixXd::Zero(runs, P);
          Eigen::Index row = -1;
          for (Eigen::Index k = 0; k < nb; ++k) {
            if (k == 0 || b.measured[static_cast<std::size_t>(k)] != b.measured[static_cast<std::size_t>(k - 1)]) ++row;
            G.row(row) += Jn.row(b0 + k) * S.residuals[b.begin + static_cast<std::size_t>(k)];
            const double sk = b.sigma.size() == 1 ? b.sigma[0] : b.sigma[static_cast<std::size_t>(k)];
            U.row(row) += Jn.row(b0 + k) * (b.resolution / sk);
            in_block[b.begin + static_cast<std::size_t>(k)] = true;
          }
          // The rounding error of each run: sum over runs of u u^T step^2 / 12 (in weighted units).
          if (b.resolution > 0) Sq += (U.transpose() * U) / 12.0;
          const Eigen::Index ng = runs;
          std::size_t window = 0;
          double tau = 1.0;
          for (Eigen::Index j = 0; j < P; ++j) {
            std::size_t w = 0;
            const Eigen::VectorXd gj = G.col(j);
            tau = std::max(tau, correlation_time(gj.data(), static_cast<std::size_t>(ng), &w));
            window = std::max(window, w);
          }
          taus[ib] = tau;
          Sl += G.transpose() * G;
          for (std::size_t l = 1; l <= window; ++l) {
            const double wl = 1.0 - static_cast<double>(l) / static_cast<double>(window + 1);
            const auto L = static_cast<Eigen::Index>(l);
            const Eigen::MatrixXd Gl = G.topRows(ng - L).transpose() * G.bottomRows(ng - L);
            Sl += wl * (Gl + Gl.transpose());
          }
        }
        for (std::size_t i = 0; i < n; ++i)
          if (!in_block[i]) Sl += S.residuals[i] * S.residuals[i] * Jn.row(static_cast<Eigen::Index>(i)).transpose() * Jn.row(static_cast<Eigen::Index>(i));
        // The larger of the two estimates of the long-run score covariance: from the residuals
        // themselves (Newey-West over runs) and from the rounding errors the readings allow.
        Eigen::MatrixXd Ch = Ainv * Sl * Ainv;
        const Eigen::MatrixXd Cq = Ainv * Sq * Ainv;
        if (Cq.diagonal().sum() > Ch.diagonal().sum()) Ch = Cq;
        if (!Ch.allFinite()) Ch = Cn;
        Eigen::VectorXd scale(P);
        for (Eigen::Index j = 0; j < P; ++j) scale(j) = std::sqrt(std::max(Ch(j, j), Cn(j, j)) / std::max(Ch(j, j), 1e-300));
        Cn = scale.asDiagonal() * Ch * scale.asDiagonal();
      }
      auto to_si = [&](const Eigen::MatrixXd& C, Eigen::MatrixXd& cov, Eigen::MatrixXd& cor) {
        cov.resize(P, P);
        cor.resize(P, P);
        for (Eigen::Index i = 0; i < P; ++i)
          for (Eigen::Index j = 0; j < P; ++j) cov(i, j) = C(i, j) / (d(i) * d(j));
        for (Eigen::Index i = 0; i < P; ++i)
          for (Eigen::Index j = 0; j < P; ++j) cor(i, j) = C(i, j) / std::sqrt(C(i, i) * C(j, j));
      };
      to_si(Cn, S.covariance_data, S.correlation_data);
      if (problem.priors.empty()) {
        S.covariance = S.covariance_data;
        S.correlation = S.correlation_data;
      } else {
        // The priors' information added to the data's: Cov = (Cov_data^-1 + diag(1 / sigma^2))^-1,
        // in the column-equilibrated units (theta_j = z_j / d_j: a prior sigma becomes sigma d_j).
        Eigen::MatrixXd info = Cn.ldlt().solve(Eigen::MatrixXd::Identity(P, P));
        for (const auto& q : problem.priors) {
          const auto j = static_cast<Eigen::Index>(q.parameter);
          info(j, j) += 1.0 / std::pow(q.sigma * d(j), 2);
        }
        const Eigen::MatrixXd Cp = info.ldlt().solve(Eigen::MatrixXd::Identity(P, P));
        to_si(Cp.allFinite() ? Cp : Cn, S.covariance, S.correlation);
      }
      for (std::size_t j = 0; j < p; ++j) se[j] = std::sqrt(S.covariance(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(j)));
      have_cov = true;
      if (smin <= 1e-8 * smax)
        S.warnings.push_back(fmt::format("the Jacobian is rank-deficient (condition number {:.3g}): standard errors are not meaningful", S.condition_number));
    }
  }
  if (!ok_final) S.warnings.push_back("the model cannot be evaluated at the optimum: no covariance");
  else if (!have_cov && n <= p) S.warnings.push_back(fmt::format("{} residuals for {} parameters: no covariance", n, p));
  else if (!have_cov) S.warnings.push_back("the Jacobian could not be evaluated or has a zero column: no covariance");
  return out;
}

/// The estimates with their bounds, and the warnings of parameters at a bound or correlated.
void report_estimates(const Evaluator& ev, const Problem& problem, const Options& options, const std::vector<double>& z_best,
                      const Covariance& cov, Summary& S) {
  const std::size_t p = ev.p();
  const std::vector<double>& se = cov.std_error;
  const bool have_cov = cov.available;

  for (std::size_t j = 0; j < p; ++j) {
    const auto& q = problem.parameters[j];
    const auto& t = ev.transforms()[j];
    const double se_data = have_cov ? std::sqrt(S.covariance_data(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(j))) : se[j];
    Estimate e{q.name, S.theta[j], se[j], se_data, q.lower, q.upper, t.log, false};
    const double zj = z_best[j];
    if (zj <= options.bound_tolerance || zj >= 1.0 - options.bound_tolerance) {
      e.at_bound = true;
      S.warnings.push_back(fmt::format("parameter {} = {:.6g} is at its {} bound: the bound, not the data, sets it", q.name, e.value,
                                       zj <= options.bound_tolerance ? "lower" : "upper"));
    }
    S.parameters.push_back(e);
  }
  if (have_cov) {
    // Groups of parameters linked by |r| above the threshold (connected components), one
    // warning per group naming its members and its strongest pair.
    std::vector<std::size_t> group(p);
    for (std::size_t i = 0; i < p; ++i) group[i] = i;
    auto root = [&](std::size_t i) {
      while (group[i] != i) i = group[i];
      return i;
    };
    auto rho = [&](std::size_t i, std::size_t j) { return S.correlation(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)); };
    for (std::size_t i = 0; i < p; ++i)
      for (std::size_t j = i + 1; j < p; ++j)
        if (std::abs(rho(i, j)) > options.correlation_threshold) group[root(j)] = root(i);
    for (std::size_t g = 0; g < p; ++g) {
      std::vector<std::size_t> members;
      for (std::size_t i = 0; i < p; ++i)
        if (root(i) == g) members.push_back(i);
      if (members.size() < 2) continue;
      std::size_t bi = members[0], bj = members[1];
      std::string names;
      for (std::size_t a = 0; a < members.size(); ++a) {
        names += (a == 0 ? "" : a + 1 == members.size() ? " and " : ", ") + S.parameters[members[a]].name;
        for (std::size_t b = a + 1; b < members.size(); ++b)
          if (std::abs(rho(members[a], members[b])) > std::abs(rho(bi, bj))) bi = members[a], bj = members[b];
      }
      S.warnings.push_back(fmt::format(
          "parameters {} are correlated (|r| > {:g}; strongest r({}, {}) = {:+.4f}): the data determine combinations of them "
          "better than each one",
          names, options.correlation_threshold, S.parameters[bi].name, S.parameters[bj].name, rho(bi, bj)));
    }
  }
}

/// The NRMSE per block: ||y - yhat|| = ||sigma r||, with the blocks' correlation times.
void block_fits(const Problem& problem, const Covariance& cov, Summary& S) {
  const std::vector<double>& taus = cov.correlation_time;
  for (std::size_t ib = 0; ib < problem.blocks.size(); ++ib) {
    const auto& b = problem.blocks[ib];
    BlockFit f{b.name, b.measured.size()};
    f.correlation_time = taus[ib];
    if (taus[ib] > 10)
      S.warnings.push_back(fmt::format(
          "the residuals of {} are correlated over about {:.0f} samples where they matter (coarse quantisation or "
          "dynamics the model lacks): the standard errors allow for it (Newey-West)",
          b.name, taus[ib]));
    const double mean = std::accumulate(b.measured.begin(), b.measured.end(), 0.0) / static_cast<double>(b.measured.size());
    double num = 0, den = 0;
    for (std::size_t i = 0; i < b.measured.size(); ++i) {
      const double s = b.sigma.size() == 1 ? b.sigma[0] : b.sigma[i];
      const double e = s * S.residuals[b.begin + i];
      num += e * e;
      den += (b.measured[i] - mean) * (b.measured[i] - mean);
    }
    f.rms = std::sqrt(num / static_cast<double>(b.measured.size()));
    f.nrmse_pct = den > 0 ? 100.0 * (1.0 - std::sqrt(num / den)) : kNaN;
    if (!(den > 0)) S.warnings.push_back(fmt::format("residual block {} has constant data: no NRMSE", b.name));
    S.blocks.push_back(f);
  }
}

}  // namespace

Summary solve(const Problem& problem, const Options& options) {
  problem.validate();
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  Evaluator ev(problem, options);
  const std::size_t p = ev.p(), n = ev.n_data();  // n: the data's residuals (the priors' follow them)
  Summary S;
  S.num_residuals = n;
  auto& E = S.evaluations;

  std::vector<double> z_start(p);
  for (std::size_t j = 0; j < p; ++j) z_start[j] = ev.transforms()[j].z(problem.parameters[j].start);
  S.initial_cost = ev.cost_z(z_start.data(), E.global_samples);

  std::vector<double> z_best = z_start;
  double c_best = S.initial_cost;
  if (options.global_starts > 0) global_stage(ev, options, z_start, S.initial_cost, E, z_best, c_best);
  refine_stage(ev, options, S, z_best, c_best);
  polish_stage(ev, options, S, z_best, c_best);
  if (!(c_best < options.failure_cost)) S.message = "the model could not be evaluated at any point tried";

  const bool ok_final = residuals_at(ev, options, z_best, n, S);
  // The stages' verdict stands unless the optimum itself cannot be used.
  const bool met = S.termination == solvers::Termination::converged;
  if (!ok_final || !(c_best < options.failure_cost)) S.termination = solvers::Termination::failure;
  const Covariance cov = covariance_stage(ev, problem, options, ok_final, S);
  report_estimates(ev, problem, options, z_best, cov, S);
  if (!met || !(c_best < options.failure_cost)) S.warnings.push_back("not converged: " + S.message);
  block_fits(problem, cov, S);
  E.failed = ev.failed;
  S.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return S;
}

std::string Summary::brief_report() const {
  return fmt::format("least squares: cost {:.6g} (start {:.6g}), {} evaluations ({} failed), {}, {:.3f} s", cost, initial_cost,
                     evaluations.total(), evaluations.failed, solvers::termination_name(termination), seconds);
}

std::string Summary::full_report() const {
  std::string s = brief_report() + "\n" + message + "\n";
  for (const auto& e : parameters)
    s += fmt::format("  {:<10} {:>14.8g} +- {:<12.4g}{}\n", e.name, e.value, e.std_error, e.at_bound ? "  (at bound)" : "");
  if (prior_ssr > 0) s += fmt::format("  prior terms: {:.6g} of the sum of squares\n", prior_ssr);
  s += fmt::format("  s^2 = {:.6g} (n = {}, p = {}), condition number {:.4g}\n", residual_variance, num_residuals, parameters.size(),
                   condition_number);
  if (!parameters.empty()) {
    s += "  correlation:\n";
    for (Eigen::Index i = 0; i < correlation.rows(); ++i) {
      s += fmt::format("    {:<10}", parameters[static_cast<std::size_t>(i)].name);
      for (Eigen::Index j = 0; j <= i; ++j) s += fmt::format(" {:+.3f}", correlation(i, j));
      s += "\n";
    }
  }
  for (const auto& b : blocks) s += fmt::format("  block {}: NRMSE fit {:.3f} %, rms error {:.4g}\n", b.name, b.nrmse_pct, b.rms);
  s += fmt::format("  evaluations: global samples {}, global local {}, refine {}, polish {}, jacobian {}\n", evaluations.global_samples,
                   evaluations.global_local, evaluations.refine, evaluations.polish, evaluations.jacobian);
  for (const auto& w : warnings) s += "  warning: " + w + "\n";
  return s;
}

}  // namespace piezo::fit
