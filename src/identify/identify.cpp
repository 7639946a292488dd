// Grey-box identification of the ch. 3 actuator from open-loop captures.
#include "identify/identify.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <set>
#include <stdexcept>

#include <Eigen/Dense>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include "config/parameters.hpp"
#include "config/range.hpp"
#include "identify/request.hpp"
#include "plant/state_space.hpp"
#include "sim/simulator.hpp"
#include "units/quantity.hpp"

namespace piezo::identify {

namespace {

const std::vector<std::string>& kActuator = actuator_parameters();

const char* unit_of(const std::string& s) {
  if (s == "R") return "Ohm";
  if (s == "C") return "F";
  if (s == "T") return "N/V";
  if (s == "m") return "kg";
  if (s == "k") return "N/m";
  if (s == "b") return "N*s/m";
  if (s == "vib_f") return "Hz";
  if (s == "vib_tau") return "s";
  return "";
}

double& actuator_value(model::ActuatorParams& a, const std::string& s) {
  if (s == "R") return a.R;
  if (s == "C") return a.C;
  if (s == "T") return a.T;
  if (s == "m") return a.m;
  if (s == "k") return a.k;
  return a.b;
}

bool contains(const std::vector<std::string>& v, const std::string& s) { return std::find(v.begin(), v.end(), s) != v.end(); }

std::string indexed(const std::string& name, std::size_t capture, std::size_t n_captures) {
  return n_captures > 1 ? fmt::format("{}[{}]", name, capture + 1) : name;
}

/// Where a free coordinate of theta goes.
struct Slot {
  enum Kind { actuator, vib_f, vib_tau } kind = actuator;
  std::string short_name;                  ///< "m", "vib_f", ...
  std::vector<std::size_t> captures;       ///< captures it applies to
  std::optional<config::Param> param;      ///< for actuator values
};

/// Per capture: the working config, its driven run and the nuisance design.
struct Work {
  Config cfg;
  sim::DrivenRun run;
  double f = 0, tau = 0;  ///< current vibration parameters
  std::size_t x_begin = 0, i_begin = 0;  ///< first residual of each block
};

/// Least squares of d on the nuisance columns (vibration sin/cos from the edge, a constant for
/// offset auto); returns the coefficients and writes Phi c into `fit`. The columns are the real
/// and imaginary parts of e^{(-1/tau + j w) s}, advanced by one complex multiplication per sample
/// on a uniform time base and evaluated directly every 64 samples and wherever the step differs
/// (drift below 1e-13 of the amplitude), so an evaluation does not pay three transcendental
/// functions per sample.
Eigen::Vector3d project(const Measurement& m, bool vib, double f, double tau, const std::vector<double>& d,
                        std::vector<double>& fit, std::vector<double>& col_s, std::vector<double>& col_c) {
  const std::size_t n = d.size();
  const bool cst = m.offset_auto;
  const double w = 2 * std::numbers::pi * f;
  col_s.assign(n, 0.0);
  col_c.assign(n, 0.0);
  if (vib && n > 1) {
    const double dt0 = m.t[1] - m.t[0];
    const double g = std::exp(-dt0 / tau), rc = g * std::cos(w * dt0), rs = g * std::sin(w * dt0);
    bool have = false;
    double zc = 0, zs = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const double sk = m.t[k] - m.t_edge;
      if (sk < 0) continue;
      const bool uniform = k > 0 && std::fabs((m.t[k] - m.t[k - 1]) - dt0) <= 1e-9 * dt0;
      if (!have || !uniform || k % 64 == 0) {
        const double e = std::exp(-sk / tau);
        zc = e * std::cos(w * sk);
        zs = e * std::sin(w * sk);
        have = true;
      } else {
        const double c2 = zc * rc - zs * rs;
        zs = zs * rc + zc * rs;
        zc = c2;
      }
      col_s[k] = zs;
      col_c[k] = zc;
    }
  }
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  const double c2v = cst ? 1.0 : 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double c[3] = {col_s[k], col_c[k], c2v};
    for (int i = 0; i < 3; ++i) {
      rhs[i] += c[i] * d[k];
      for (int j = 0; j < 3; ++j) A(i, j) += c[i] * c[j];
    }
  }
  // Unused columns: identity rows so the solve leaves them at 0.
  for (int i = 0; i < 3; ++i)
    if (!(A(i, i) > 0)) A(i, i) = 1, rhs[i] = 0;
  const Eigen::Vector3d coef = A.ldlt().solve(rhs);
  fit.resize(n);
  for (std::size_t k = 0; k < n; ++k) fit[k] = coef[0] * col_s[k] + coef[1] * col_c[k] + coef[2] * c2v;
  return coef;
}

Derived delta(const fit::Summary& s, const std::vector<std::pair<int, double>>& log_derivs, double value) {
  // var(ln g) = sum_ij a_i a_j cov_ij / (theta_i theta_j), a_i = d ln g / d ln theta_i
  double var = 0;
  for (auto [i, ai] : log_derivs)
    for (auto [j, aj] : log_derivs)
      var += ai * aj * s.covariance(i, j) / (s.theta[static_cast<std::size_t>(i)] * s.theta[static_cast<std::size_t>(j)]);
  return {value, std::fabs(value) * std::sqrt(std::max(var, 0.0))};
}

}  // namespace

fit::Options default_solver() {
  fit::Options o;
  o.global_xtol = 1e-2;  // the local runs only have to find the right valley
  o.refine_xtol = 1e-4;  // the polish does the rest (same optimum to 1e-9 relative, measured)
  return o;
}

void Options::validate() const {
  if (free.empty()) throw std::invalid_argument("free: at least one actuator parameter must be free");
  std::set<std::string> seen;
  for (const auto& f : free) {
    if (!contains(kActuator, f))
      throw std::invalid_argument(fmt::format("free: '{}' is not an actuator parameter (expected R, C, T, m, k or b)", f));
    if (!seen.insert(f).second) throw std::invalid_argument(fmt::format("free: '{}' is given twice", f));
  }
  std::set<std::string> seen_pc;
  for (const auto& p : per_capture) {
    if (!contains(free, p))
      throw std::invalid_argument(fmt::format("per-capture: '{}' is not a free parameter (free: {})", p, fmt::join(free, ",")));
    if (!seen_pc.insert(p).second) throw std::invalid_argument(fmt::format("per-capture: '{}' is given twice", p));
  }
  for (const auto& [name, b] : bounds) {
    if (!contains(kActuator, name) && name != "vib_f" && name != "vib_tau")
      throw std::invalid_argument(fmt::format("bounds: '{}' is not a fitted quantity (R C T m k b vib_f vib_tau)", name));
    if (contains(kActuator, name) && !contains(free, name))
      throw std::invalid_argument(fmt::format("bounds {}: {} is not free (free: {})", name, name, fmt::join(free, ",")));
    if ((name == "vib_f" || name == "vib_tau") && nuisance == Nuisance::none)
      throw std::invalid_argument(fmt::format("bounds {}: there is no vibration nuisance (nuisance none)", name));
    if (!(std::isfinite(b.lower) && std::isfinite(b.upper) && b.lower > 0 && b.lower < b.upper))
      throw std::invalid_argument(fmt::format("bounds {}: expected 0 < lower < upper, got {:g} : {:g}", name, b.lower, b.upper));
  }
  for (const auto& [name, q] : priors) {
    if (!contains(kActuator, name))
      throw std::invalid_argument(fmt::format("prior {}: '{}' is not an actuator parameter (expected R, C, T, m, k or b)", name, name));
    if (!contains(free, name))
      throw std::invalid_argument(fmt::format("prior {}: {} is not free (free: {}); a prior needs a parameter the fit estimates", name, name, fmt::join(free, ",")));
    if (!(std::isfinite(q.mean) && q.mean > 0 && std::isfinite(q.sigma) && q.sigma > 0))
      throw std::invalid_argument(fmt::format("prior {}: expected a mean > 0 and an uncertainty > 0, got {:g} +- {:g}", name, q.mean, q.sigma));
  }
  if (!(bound_factor > 1 && std::isfinite(bound_factor)))
    throw std::invalid_argument(fmt::format("bound_factor: expected a finite value > 1, got {:g}", bound_factor));
  for (const Bounds* b : {&vibration_frequency, &vibration_decay})
    if (!(b->lower > 0 && b->lower < b->upper && std::isfinite(b->upper)))
      throw std::invalid_argument("vibration bounds: expected 0 < lower < upper");
  solver.validate();
}

namespace {

/// The free coordinates of theta and their boxes: the actuator's free parameters (one per capture
/// for a per-capture one) and the vibration nuisance of each displacement capture.
std::vector<Slot> free_coordinates(const Config& base, const std::vector<Measurement>& data, const Options& opt,
                                   fit::Problem& prob) {
  const std::size_t nc = data.size();
  const bool vib = opt.nuisance == Nuisance::vibration;
  std::vector<Slot> slots;
  auto box = [&](const std::string& name, double start, Bounds dflt) {
    const auto it = opt.bounds.find(name);
    const Bounds b = it != opt.bounds.end() ? it->second : dflt;
    if (!(start >= b.lower && start <= b.upper))
      throw std::invalid_argument(fmt::format("bounds {}: the start value {} lies outside {} : {}", name,
                                              units::format(start, unit_of(name)), units::format(b.lower, unit_of(name)),
                                              units::format(b.upper, unit_of(name))));
    return b;
  };
  for (const auto& name : opt.free) {
    const config::Param p = config::param(base, name);
    const double start = p.get(base);
    Bounds dflt{start / opt.bound_factor, start * opt.bound_factor};
    const Bounds b = box(name, start, dflt);
    for (double v : {b.lower, b.upper})
      if (auto why = p.check(v); !why.empty()) throw std::invalid_argument("bounds " + name + ": " + why);
    const bool per = contains(opt.per_capture, name) && nc > 1;
    for (std::size_t c = 0; c < (per ? nc : 1); ++c) {
      Slot s;
      s.short_name = name;
      s.param = p;
      if (per) s.captures = {c};
      else
        for (std::size_t k = 0; k < nc; ++k) s.captures.push_back(k);
      slots.push_back(std::move(s));
      if (const auto q = opt.priors.find(name); q != opt.priors.end())
        prob.priors.push_back({prob.parameters.size(), q->second.mean, q->second.sigma});
      prob.parameters.push_back({per ? indexed(name, c, nc) : name, start, b.lower, b.upper, fit::Scale::log});
    }
  }
  if (vib) {
    for (std::size_t c = 0; c < nc; ++c) {
      if (!data[c].displacement) continue;
      for (int which = 0; which < 2; ++which) {
        Slot s;
        s.kind = which == 0 ? Slot::vib_f : Slot::vib_tau;
        s.short_name = which == 0 ? "vib_f" : "vib_tau";
        s.captures = {c};
        const Bounds d = which == 0 ? opt.vibration_frequency : opt.vibration_decay;
        const auto it = opt.bounds.find(s.short_name);
        const Bounds b = it != opt.bounds.end() ? it->second : d;
        const double start = std::sqrt(b.lower * b.upper);
        slots.push_back(s);
        prob.parameters.push_back({indexed(s.short_name, c, nc), start, b.lower, b.upper, fit::Scale::log});
      }
    }
  }
  return slots;
}

/// The residual layout: one block per channel and capture, in capture order.
std::vector<Work> residual_layout(const Config& base, const std::vector<Measurement>& data, fit::Problem& prob) {
  const std::size_t nc = data.size();
  std::vector<Work> work(nc);
  std::size_t n = 0;
  for (std::size_t c = 0; c < nc; ++c) {
    work[c].cfg = base;
    const auto& m = data[c];
    const std::string suffix = nc > 1 ? fmt::format("[{}]", c + 1) : "";
    if (m.displacement) {
      work[c].x_begin = n;
      prob.blocks.push_back({m.displacement->name + suffix, n, m.displacement->values, {m.displacement->sigma}, m.displacement->lsb});
      n += m.t.size();
    }
    if (m.current) {
      work[c].i_begin = n;
      prob.blocks.push_back({m.current->name + suffix, n, m.current->values, {m.current->sigma}, m.current->lsb});
      n += m.t.size();
    }
  }
  prob.num_residuals = n;
  return work;
}

/// Runs every capture at theta on the exact path: the residuals of each channel after the
/// nuisance projection, and on request the curves and nuisance estimates of a Result.
class CaptureModel {
 public:
  CaptureModel(const Config& base, const std::vector<Measurement>& data, const Options& opt, std::vector<Slot> slots,
               std::vector<Work> work, const Progress& progress)
      : data(data), slots(std::move(slots)), work(std::move(work)), progress(progress),
        vib(opt.nuisance == Nuisance::vibration), so(base.sim) {
    // The exact path; CVODE where the scenario has H(q) (fixed from a loading-curve fit: the
    // hysteresis elements are not fitted here, the rest is) or a two-slope spring (its
    // k_compression fixed at the base's value).
    const auto& a = base.scenario.actuator;
    so.integrator = a.hysteresis == model::Hysteresis::none && !a.asymmetric() ? sim::IntegratorKind::exact
                                                                               : sim::IntegratorKind::auto_;
  }
  /// Fills the residuals (when r != nullptr) and the curves (record); false when a run fails.
  bool operator()(const double* theta, double* r, Result* record);

  const std::vector<Measurement>& data;
  std::vector<Slot> slots;
  std::vector<Work> work;
  const Progress& progress;
  const bool vib;
  sim::SimOptions so;
  long evaluations = 0;

 private:
  double best = HUGE_VAL;
  std::chrono::steady_clock::time_point last_report = std::chrono::steady_clock::now();
  std::vector<double> d, nfit, col_s, col_c;
};

bool CaptureModel::operator()(const double* theta, double* r, Result* record) {
  const std::size_t nc = data.size();
  for (std::size_t j = 0; j < slots.size(); ++j) {
    const Slot& s = slots[j];
    for (std::size_t c : s.captures) {
      if (s.kind == Slot::vib_f) work[c].f = theta[j];
      else if (s.kind == Slot::vib_tau) work[c].tau = theta[j];
      else if (!s.param->try_set(work[c].cfg, theta[j]).empty()) return false;
    }
  }
  double cost = 0;
  for (std::size_t c = 0; c < nc; ++c) {
    const Measurement& m = data[c];
    Work& w = work[c];
    sim::run_driven(w.cfg.scenario, m.drive, m.t, so, w.run);
    if (w.run.status != sim::Status::ok) return false;
    CaptureResult* cr = record ? &record->captures[c] : nullptr;
    if (m.displacement) {
      const auto& y = m.displacement->values;
      d.resize(y.size());
      for (std::size_t k = 0; k < y.size(); ++k) d[k] = y[k] - w.run.x_sensed[k];
      const Eigen::Vector3d coef = project(m, vib, w.f, w.tau, d, nfit, col_s, col_c);
      const double inv = 1.0 / m.displacement->sigma;
      for (std::size_t k = 0; k < y.size(); ++k) {
        const double rk = (d[k] - nfit[k]) * inv;
        cost += rk * rk;
        if (r) r[w.x_begin + k] = rk;
      }
      if (cr) {
        cr->x_measured = y;
        cr->x_nuisance = nfit;
        cr->x_fitted.resize(y.size());
        for (std::size_t k = 0; k < y.size(); ++k) cr->x_fitted[k] = w.run.x_sensed[k] + nfit[k];
        if (vib) {
          VibrationEstimate ve;
          ve.amplitude = std::hypot(coef[0], coef[1]);
          ve.phase = std::atan2(coef[1], coef[0]);  // A sin(ws + phi) = A cos(phi) sin + A sin(phi) cos
          cr->vibration = ve;
        }
        if (m.offset_auto) cr->offset = coef[2];
      }
    }
    if (m.current) {
      const auto& y = m.current->values;
      const double inv = 1.0 / m.current->sigma;
      for (std::size_t k = 0; k < y.size(); ++k) {
        const double rk = (y[k] - w.run.current[k]) * inv;
        cost += rk * rk;
        if (r) r[w.i_begin + k] = rk;
      }
      if (cr) {
        cr->i_measured = y;
        cr->i_fitted = w.run.current;
      }
    }
    if (cr) {
      cr->t = m.t;
      cr->actuator = w.cfg.scenario.actuator;
    }
  }
  ++evaluations;
  if (progress && std::isfinite(cost)) {
    best = std::min(best, 0.5 * cost);
    const auto now = std::chrono::steady_clock::now();
    if (now - last_report > std::chrono::milliseconds(200)) {
      last_report = now;
      progress(evaluations, best);
    }
  }
  return std::isfinite(cost);
}

/// The estimates: R C T m k b (fixed ones at their configured value), then per capture and nuisance.
void collect_estimates(const Config& base, const Options& opt, const std::vector<Slot>& slots, Result& res) {
  const fit::Summary& s = res.summary;
  const std::size_t nc = res.captures.size();
  auto estimate = [&](std::size_t j, const std::string& name, const std::string& unit) {
    const fit::Estimate& e = s.parameters[j];
    ParameterEstimate pe{name, unit, e.value, e.std_error, e.std_error_data, std::nullopt, false, e.at_bound, e.lower, e.upper};
    if (const auto q = opt.priors.find(slots[j].short_name); q != opt.priors.end() && slots[j].kind == Slot::actuator)
      pe.prior = q->second;
    return pe;
  };
  for (const auto& name : kActuator) {
    const auto it = std::find_if(slots.begin(), slots.end(),
                                 [&](const Slot& sl) { return sl.kind == Slot::actuator && sl.short_name == name; });
    if (it == slots.end()) {
      const double v = config::param(base, name).get(base);
      res.params.push_back({name, unit_of(name), v, 0.0, 0.0, std::nullopt, true, false, v, v});
    } else {
      res.params.push_back(estimate(static_cast<std::size_t>(it - slots.begin()), name, unit_of(name)));
    }
  }
  for (std::size_t j = 0; j < slots.size(); ++j) {
    const Slot& sl = slots[j];
    const std::size_t c = sl.captures.front();
    if (sl.kind == Slot::actuator && sl.captures.size() == 1 && nc > 1)
      res.captures[c].params.push_back(estimate(j, sl.short_name, unit_of(sl.short_name)));
    if (sl.kind == Slot::vib_f) res.captures[c].vibration->frequency = estimate(j, "vib_f", "Hz");
    if (sl.kind == Slot::vib_tau) res.captures[c].vibration->decay = estimate(j, "vib_tau", "s");
  }
}

/// Per capture: the derived quantities (delta method over the free coordinates), NRMSE and RMS
/// per channel; then the NRMSE per role over all captures.
void derive_quantities(const std::vector<Measurement>& data, const std::vector<Slot>& slots, Result& res) {
  const fit::Summary& s = res.summary;
  const std::size_t nc = data.size();
  for (std::size_t c = 0; c < nc; ++c) {
    CaptureResult& cr = res.captures[c];
    cr.files = data[c].files;
    cr.format = data[c].format;
    cr.smoothing = data[c].smoothing;
    if (data[c].displacement) cr.x_channel = data[c].displacement->name;
    if (data[c].current) cr.i_channel = data[c].current->name;
    auto coord = [&](const std::string& name) -> int {
      for (std::size_t j = 0; j < slots.size(); ++j)
        if (slots[j].kind == Slot::actuator && slots[j].short_name == name && std::find(slots[j].captures.begin(), slots[j].captures.end(), c) != slots[j].captures.end())
          return static_cast<int>(j);
      return -1;
    };
    auto terms = [&](std::initializer_list<std::pair<const char*, double>> l) {
      std::vector<std::pair<int, double>> v;
      for (auto [nm, a] : l)
        if (int j = coord(nm); j >= 0) v.emplace_back(j, a);
      return v;
    };
    const auto& a = cr.actuator;
    const double fr = plant::resonance_hz(a);
    cr.derived.resonance_hz = delta(s, terms({{"k", 0.5}, {"m", -0.5}}), fr);
    cr.derived.t_p_min = delta(s, terms({{"k", -0.5}, {"m", 0.5}}), 1.0 / (3.0 * fr));
    cr.derived.damping_ratio = delta(s, terms({{"b", 1.0}, {"k", -0.5}, {"m", -0.5}}), plant::damping_ratio(a));
    cr.derived.static_gain = delta(s, terms({{"T", 1.0}, {"k", -1.0}}), a.T / a.k);
    const auto& m = data[c];
    auto put = [&](const MeasuredChannel& ch, const std::vector<double>& y, const std::vector<double>& yhat) {
      cr.nrmse_pct[ch.name] = fit::nrmse_fit_percent(y, yhat);
      double ss = 0;
      for (std::size_t k = 0; k < y.size(); ++k) ss += (y[k] - yhat[k]) * (y[k] - yhat[k]);
      cr.rms[ch.name] = std::sqrt(ss / static_cast<double>(y.size()));
      cr.sigma[ch.name] = ch.sigma;
    };
    if (m.displacement) put(*m.displacement, cr.x_measured, cr.x_fitted);
    if (m.current) put(*m.current, cr.i_measured, cr.i_fitted);
    for (const auto& w : m.warnings) res.warnings.push_back(w);
  }
  // Per role over all captures.
  for (const char* role : {"displacement", "current"}) {
    std::vector<double> y, yhat;
    for (std::size_t c = 0; c < nc; ++c) {
      const auto& cr = res.captures[c];
      const bool x = std::string(role) == "displacement";
      const auto& a = x ? cr.x_measured : cr.i_measured;
      const auto& b = x ? cr.x_fitted : cr.i_fitted;
      y.insert(y.end(), a.begin(), a.end());
      yhat.insert(yhat.end(), b.begin(), b.end());
    }
    if (!y.empty()) res.nrmse_pct[role] = fit::nrmse_fit_percent(y, yhat);
  }
}

/// Identifiability in words (warnings) and when the result should not be used (problems).
void assess(const std::vector<Measurement>& data, const Options& opt, Result& res) {
  const fit::Summary& s = res.summary;
  const std::size_t nc = data.size();
  for (const auto& w : s.warnings) res.warnings.push_back(w);
  const bool any_current = std::any_of(data.begin(), data.end(), [](const Measurement& m) { return m.current.has_value(); });
  const bool any_x = std::any_of(data.begin(), data.end(), [](const Measurement& m) { return m.displacement.has_value(); });
  if (!any_current && contains(opt.free, "C"))
    res.warnings.push_back(
        "no current channel: C is seen only through the electrical time constant R C in the displacement; expect a wide "
        "standard error for C and a strong correlation with R and T");
  if (!any_x)
    res.warnings.push_back("no displacement channel: m, k and b are seen only through the motional current T v");
  if (std::isfinite(s.residual_variance) && s.residual_variance > 4)
    res.warnings.push_back(fmt::format(
        "the residuals are {:.3g} times the noise floor (s^2 = {:.3g}): the model does not explain the data to the noise "
        "level; the standard errors include that misfit",
        std::sqrt(s.residual_variance), s.residual_variance));
  // When the result should not be used, in words (piezo-fit exits 2).
  if (s.termination != solvers::Termination::converged) res.problems.push_back("the estimator did not converge: " + s.message);
  for (const auto& p : res.params)
    if (!p.fixed && p.at_bound)
      res.problems.push_back(fmt::format("{} ended at its {} bound ({}): the box, not the data, sets it", p.name,
                                         std::fabs(p.value - p.lower) <= std::fabs(p.value - p.upper) ? "lower" : "upper",
                                         units::format(p.value, p.unit)));
  for (const auto& c : res.captures)
    for (const auto& p : c.params)
      if (p.at_bound)
        res.problems.push_back(fmt::format("{} of capture {} ended at a bound ({})", p.name,
                                           static_cast<std::size_t>(&c - res.captures.data()) + 1, units::format(p.value, p.unit)));
  if (std::isfinite(s.residual_variance) && s.residual_variance > 100)
    res.problems.push_back(fmt::format("the residuals are {:.3g} times the noise floor: the model does not describe this "
                                       "capture (check the channels, the sensor gain and the window)",
                                       std::sqrt(s.residual_variance)));
  if (!opt.per_capture.empty() && nc == 1)
    res.warnings.push_back("per-capture parameters with a single capture: they are ordinary free parameters");
}

}  // namespace

Result identify(const Config& base, const std::vector<Measurement>& data, const Options& opt,
                const Progress& progress) {
  opt.validate();
  if (data.empty()) throw std::invalid_argument("no capture to fit");
  const auto t_start = std::chrono::steady_clock::now();
  const std::size_t nc = data.size();
  for (const auto& m : data)
    if (!m.displacement && !m.current) throw std::invalid_argument("a capture has neither displacement nor current");

  fit::Problem prob;
  std::vector<Slot> slots = free_coordinates(base, data, opt, prob);
  std::vector<Work> work = residual_layout(base, data, prob);
  CaptureModel model(base, data, opt, std::move(slots), std::move(work), progress);
  prob.residuals = [&](const double* theta, double* r) { return model(theta, r, nullptr); };

  Result res;
  // Sobol points of the global stage: 0 asks for identify's 27 p (at least 128) rather than the
  // estimator's 64 p: the four shared captures' optima are the same to 7 digits with 28 % fewer
  // evaluations (docs/fit.md: evaluation counts).
  fit::Options solver = opt.solver;
  if (solver.global_samples == 0)
    solver.global_samples = std::max(128, 27 * static_cast<int>(prob.parameters.size()));
  res.summary = fit::solve(prob, solver);
  res.captures.resize(nc);
  if (!model(res.summary.theta.data(), nullptr, &res))
    throw std::runtime_error("the model cannot be evaluated at the optimum (a driven run failed)");
  collect_estimates(base, opt, model.slots, res);
  derive_quantities(data, model.slots, res);
  assess(data, opt, res);
  res.evaluations = model.evaluations;
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return res;
}

std::pair<std::string, Bounds> parse_bounds(const Config& base, const std::string& text) {
  config::RangeRules rules;
  rules.form = "NAME=LOWER:UPPER, e.g. m=0.1kg:2kg or k=50%:200%";
  rules.check_values = false;  // 0 < lower < upper below; the box may reach past the schema's limits
  const auto eq = text.find('=');
  const std::string name = eq == std::string::npos ? std::string() : text.substr(0, eq);
  Bounds b;
  std::string fitted;
  try {
    if (name == "vib_f" || name == "vib_tau") {
      rules.relative = false;  // no start value to take a % of
      const config::Interval i = config::parse_interval(text.substr(eq + 1), name == "vib_f" ? "frequency" : "time", rules);
      b = {i.lo, i.hi};
      fitted = name;
    } else {
      const config::Range r = config::parse_range(base, text, rules);
      fitted = r.path.rfind("actuator.", 0) == 0 ? r.path.substr(9) : r.path;
      if (!contains(kActuator, fitted))
        throw std::invalid_argument(fmt::format("'{}' is not a fitted quantity (R C T m k b vib_f vib_tau)", config::printable(r.name)));
      b = {r.lo_si(), r.hi_si()};
    }
  } catch (const std::invalid_argument& e) {
    const std::string w = e.what();
    // The range parser quotes the text itself; quote the whole argument once.
    const std::string why = w.rfind('\'', 0) == 0 && w.find("': ") != std::string::npos ? w.substr(w.find("': ") + 3) : w;
    throw std::invalid_argument(fmt::format("bounds '{}': {}", config::printable(text), why));
  }
  if (!(b.lower > 0 && b.lower < b.upper && std::isfinite(b.upper)))
    throw std::invalid_argument(fmt::format("bounds '{}': expected 0 < lower < upper", config::printable(text)));
  return {fitted, b};
}

std::map<std::string, Bounds> parse_bounds(const Config& base, const std::vector<std::string>& texts) {
  std::map<std::string, Bounds> out;
  std::map<std::string, std::string> given;
  for (const auto& t : texts) {
    auto [name, b] = parse_bounds(base, t);
    if (const auto it = given.find(name); it != given.end())
      throw std::invalid_argument(fmt::format("bounds '{}': {} already has a box ('{}')", config::printable(t), name,
                                              config::printable(it->second)));
    given[name] = t;
    out[name] = b;
  }
  return out;
}

std::pair<std::string, Prior> parse_prior(const Config& base, const std::string& text) {
  const auto eq = text.find('=');
  std::size_t pm = text.find("\xC2\xB1"), pm_len = 2;  // U+00B1 in UTF-8
  if (pm == std::string::npos) pm = text.find("+-"), pm_len = 2;
  if (eq == std::string::npos || eq == 0 || pm == std::string::npos || pm < eq)
    throw std::invalid_argument(
        fmt::format("prior '{}': expected NAME=VALUE\u00b1UNCERTAINTY, e.g. k=90N/um\u00b110% or C=9.6uF+-0.2uF", text));
  const std::string name = text.substr(0, eq), mean = text.substr(eq + 1, pm - eq - 1), unc = text.substr(pm + pm_len);
  if (!contains(kActuator, name))
    throw std::invalid_argument(fmt::format("prior '{}': '{}' is not an actuator parameter (R C T m k b)", text, name));
  const auto& kind = units::kind(config::param(base, name).info().kind);
  Prior q;
  try {
    q.mean = units::parse_as(mean, kind);
  } catch (const std::exception& e) {
    throw std::invalid_argument(fmt::format("prior '{}': '{}': {}", text, mean, e.what()));
  }
  try {
    if (!unc.empty() && unc.back() == '%') q.sigma = units::parse(unc).si * q.mean;
    else q.sigma = units::parse_as(unc, kind);
  } catch (const std::exception& e) {
    throw std::invalid_argument(fmt::format("prior '{}': '{}': expected a percentage or a {}: {}", text, unc, kind.name, e.what()));
  }
  if (!(std::isfinite(q.mean) && q.mean > 0))
    throw std::invalid_argument(fmt::format("prior '{}': expected a value > 0", text));
  if (!(std::isfinite(q.sigma) && q.sigma > 0))
    throw std::invalid_argument(fmt::format("prior '{}': expected an uncertainty > 0", text));
  return {name, q};
}

Config fitted_config(const Config& base, const Result& result, std::size_t capture) {
  if (capture >= result.captures.size())
    throw std::invalid_argument(fmt::format("fitted_config: capture {} of {}", capture + 1, result.captures.size()));
  Config c = base;
  // The controller's x -> V map follows the fitted plant when the base used the automatic one.
  const double x_auto = base.scenario.chain.span_displacement(base.scenario.actuator.dc_gain());
  const bool was_auto = std::fabs(base.scenario.chain.x_max - x_auto) <= 1e-9 * std::fabs(x_auto);
  model::ActuatorParams a = result.captures[capture].actuator;
  for (const auto& name : kActuator) config::set(c, name, actuator_value(a, name));
  if (was_auto) config::set_text(c, "chain.mapping.x_max", "auto");
  return c;
}

}  // namespace piezo::identify
