#include "sim/linear_plant_simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <variant>
#include <vector>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "lti/discretize.hpp"
#include "lti/system.hpp"
#include "reference/trajectory.hpp"
#include "sim/hold_cache.hpp"
#include "units/quantity.hpp"

namespace piezo::sim {

chain::SignalChain linear_plant_chain(const chain::SignalChain& chain) {
  chain::SignalChain c = chain;
  c.divider.enabled = false;  // position_from_adc(v) = v
  c.sensor.enabled = false;
  c.v_span = 1.0;  // dac_command(u) = u
  c.x_max = 1.0;
  return c;
}

namespace {

// The largest |x| the reference asks for (1 for a zero reference): the scale of the divergence check.
double reference_scale(const reference::Shape& shape) {
  double m = 0.0;
  if (const auto* tz = std::get_if<reference::Trapezoid>(&shape))
    m = std::max({std::fabs(tz->x_start), std::fabs(tz->x_high), std::fabs(tz->x_low)});
  else if (const auto* st = std::get_if<reference::Step>(&shape))
    m = std::max(std::fabs(st->x0), std::fabs(st->x1));
  else if (const auto* pw = std::get_if<reference::Pwl>(&shape))
    for (double x : pw->x) m = std::max(m, std::fabs(x));
  return m > 0.0 ? m : 1.0;
}

// The plant's exact ZOH propagators per step length, in real time: over a hold of h with input
// u, x(t0 + h) = Phi(h) x(t0) + Gamma(h) u. The realisation runs in scaled time sigma = w0 t, so
// Phi(h) = e^{A w0 h} (lti::hold_integrals over w0 h). At most kSize lengths are kept.
class Propagators {
 public:
  explicit Propagators(const lti::StateSpace& ss) : A_(ss.A), B_(ss.B), w0_(ss.w0) {}

  void apply(double h, const Eigen::VectorXd& x, double u, Eigen::VectorXd& out) {
    if (h <= 0.0) {
      out = x;
      return;
    }
    const Entry& e = get(h);
    out.noalias() = e.phi * x;
    out += e.gam * u;
  }

 private:
  struct Entry {
    double h;
    Eigen::MatrixXd phi;
    Eigen::VectorXd gam;
  };
  const Entry& get(double h) {
    if (last_ < cache_.size() && HoldCache::same_step(cache_[last_].h, h)) return cache_[last_];
    for (std::size_t i = 0; i < cache_.size(); ++i)
      if (HoldCache::same_step(cache_[i].h, h)) return cache_[last_ = i];
    if (cache_.size() >= kSize) cache_.erase(cache_.begin());
    const lti::HoldIntegrals hi = lti::hold_integrals(A_, B_, w0_ * h, false);
    cache_.push_back({h, hi.phi, hi.gamma.col(0)});
    last_ = cache_.size() - 1;
    return cache_.back();
  }
  static constexpr std::size_t kSize = 64;
  Eigen::MatrixXd A_;
  Eigen::MatrixXd B_;
  double w0_;
  std::vector<Entry> cache_;
  std::size_t last_ = 0;
};

// One run: the digital loop at the samples, the held input between them.
class LinearLoop {
 public:
  LinearLoop(const Scenario& sc, const SimOptions& opt, SampleController& ctrl, SimResult& res, const MetricsRun* lean)
      : sc_(sc),
        opt_(opt),
        ctrl_(ctrl),
        res_(res),
        lean_(lean),
        ss_(lti::to_state_space(sc.linear_plant->G)),
        discrete_(sc.linear_plant->G.domain == lti::Domain::discrete),
        prop_(ss_),
        gen_(sc.reference, sc.resolved_triggers(), sc.controller.sample_time()),
        Ts_(sc.controller.sample_time()),
        tau_(sc.controller.computation_delay()),
        dt_(opt.output_dt),
        eps_t_(1e-9 * std::min(opt.output_dt, sc.controller.sample_time())),
        keep_from_(lean ? lean->from : -HUGE_VAL),
        y_lim_(opt.divergence_factor * reference_scale(sc.reference)),
        x_(Eigen::VectorXd::Zero(ss_.A.rows())),
        xs_(x_) {
    if (discrete_ && tau_ > 0.0)
      throw std::invalid_argument(
          "controller.computation_delay: a discrete plant (plant.dt) is updated at the samples only; set it to 0");
    ctrl_.reset();
  }

  void run() {
    const double t_end = opt_.t_end;
    for (long n = 0;; ++n) {
      const double t_n = static_cast<double>(n) * Ts_;
      if (t_n > t_end + eps_t_) break;
      if (t_pending_ <= t_n + eps_t_) apply_pending();  // tau = Ts: the update of sample n-1 lands on t_n
      sample(t_n);
      if (row_due(t_n)) record(t_n, x_);
      res_.t_end_reached = t_n;
      if (diverged(t_n) || stopped(t_n)) return;
      const double t_next = std::min(static_cast<double>(n + 1) * Ts_, t_end);
      if (t_next <= t_n + eps_t_) break;
      if (discrete_) {
        rows_until(t_n, t_next, false);
        if (t_next >= static_cast<double>(n + 1) * Ts_ - eps_t_) {  // x[n+1] = A x[n] + B u[n]
          xs_.noalias() = ss_.A * x_;
          xs_ += ss_.B * u_held_;
          x_.swap(xs_);
        }
      } else {
        // [t_n, t_n + tau] with the old input, then the DAC update, then [t_n + tau, t_next].
        double t_seg = t_n;
        if (t_pending_ < t_next - eps_t_) {
          segment(t_seg, t_pending_);
          t_seg = t_pending_;
          apply_pending();
        }
        segment(t_seg, t_next);
        if (t_pending_ <= t_next + eps_t_ && t_next < static_cast<double>(n + 1) * Ts_ - eps_t_) apply_pending();
      }
      res_.t_end_reached = t_next;
      if (diverged(t_next) || stopped(t_next)) return;
      if (t_next >= t_end - eps_t_ && t_next < static_cast<double>(n + 1) * Ts_ - eps_t_) {
        if (row_due(t_next)) record(t_next, x_);  // t_end is not a sample instant: close the trace there
        break;
      }
    }
  }

  long limited_samples() const { return limited_; }
  const reference::Generator& generator() const { return gen_; }

 private:
  double output(const Eigen::VectorXd& x) const { return ss_.C.dot(x) + ss_.D * u_held_; }

  // Sample n: the ADC reads y, the reference advances, the controller computes its command.
  void sample(double t_n) {
    y_adc_ = output(x_);
    x_ref_ = gen_.sample(t_n);
    if (gen_.controller_active()) {
      cmd_ = ctrl_.step(x_ref_, y_adc_);
      u_ = ctrl_.u();
      if (ctrl_.raw_output() != u_) ++limited_;
    }
    ++res_.stats.samples;
    if (tau_ > 0.0) {
      pending_ = cmd_;
      t_pending_ = t_n + tau_;
    } else {
      u_held_ = cmd_;
    }
  }
  void apply_pending() {
    u_held_ = pending_;
    t_pending_ = HUGE_VAL;
  }

  bool row_due(double t) const {
    return std::fabs(static_cast<double>(k_out_) * dt_ - t) <= eps_t_ && t <= opt_.t_end + eps_t_;
  }

  // Output rows in [t0, t1) (those not yet written), from the state x_ at t0 and the held input;
  // a continuous plant then moves x_ to t1.
  void rows_until(double t0, double t1, bool propagate) {
    for (;;) {
      const double t_o = static_cast<double>(k_out_) * dt_;
      if (t_o >= t1 - eps_t_ || t_o > opt_.t_end + eps_t_) break;
      if (propagate) {
        prop_.apply(t_o - t0, x_, u_held_, xs_);
        record(t_o, xs_);
      } else {
        record(t_o, x_);
      }
    }
  }
  void segment(double t0, double t1) {
    rows_until(t0, t1, true);
    prop_.apply(t1 - t0, x_, u_held_, xs_);
    x_.swap(xs_);
    ++res_.stats.segments_exact;
  }

  void record(double t, const Eigen::VectorXd& x) {
    ++k_out_;
    if (t < keep_from_ - eps_t_) return;
    const double y = output(x);
    auto& tr = res_.trace;
    tr.t.push_back(t);
    tr.x_travel.push_back(y);
    tr.v_amp.push_back(u_held_);
    tr.i.push_back(0.0);
    tr.vc.push_back(0.0);
    tr.i_amp.push_back(0.0);
    tr.i_branch.push_back(0.0);
    if (lean_ && lean_->watch && lean_->watch->feed(t, y)) watch_missed_ = true;
    if (lean_) return;
    tr.x_ref.push_back(x_ref_);
    tr.x.push_back(y);
    // dy/dt of the smooth part (D u is held): w0 C (A x + B u) in real time.
    tr.v.push_back(discrete_ ? 0.0 : ss_.w0 * (ss_.C.dot(ss_.A * x) + ss_.C.dot(ss_.B) * u_held_));
    tr.x_sensed.push_back(y_adc_);
    tr.v_sensor.push_back(y);
    tr.v_adc.push_back(y_adc_);
    tr.u.push_back(u_);
    tr.v_dac.push_back(u_held_);
    tr.p.push_back(0.0);
    tr.f_ext.push_back(0.0);
  }

  bool diverged(double t) {
    std::string why;
    const double y = output(x_);
    if (!x_.allFinite()) why = "the state is not finite";
    else if (std::fabs(y) > y_lim_)
      why = fmt::format("|y| = {:.6g} exceeds {:g} x the reference's largest |x|", std::fabs(y), opt_.divergence_factor);
    else if (!std::isfinite(ctrl_.raw_output()))
      why = "the controller output is not finite";
    if (why.empty()) return false;
    res_.status = Status::diverged;
    res_.message = fmt::format("diverged at t = {}: {}", units::format(t, "s"), why);
    return true;
  }
  bool stopped(double t) {
    if (!watch_missed_) return false;
    res_.status = Status::stopped;
    res_.message = fmt::format("stopped at t = {}: {} limit missed", units::format(t, "s"), lean_->watch->which());
    return true;
  }

  const Scenario& sc_;
  const SimOptions& opt_;
  SampleController& ctrl_;
  SimResult& res_;
  const MetricsRun* lean_;
  lti::StateSpace ss_;
  bool discrete_;
  Propagators prop_;
  reference::Generator gen_;
  double Ts_, tau_, dt_, eps_t_, keep_from_, y_lim_;
  Eigen::VectorXd x_, xs_;
  long k_out_ = 0, limited_ = 0;
  double x_ref_ = 0.0, y_adc_ = 0.0, cmd_ = 0.0, u_ = 0.0, u_held_ = 0.0;
  double pending_ = 0.0, t_pending_ = HUGE_VAL;
  bool watch_missed_ = false;
};

}  // namespace

void simulate_linear_plant(const Scenario& sc, const SimOptions& opt, SampleController* ctrl_in, SimResult& res,
                           const MetricsRun* lean) {
  if (!sc.linear_plant) throw std::invalid_argument("simulate_linear_plant: the scenario has no linear plant");
  sc.linear_plant->require_model("a co-simulation (piezo-sim run)");
  const auto wall0 = std::chrono::steady_clock::now();
  const chain::SignalChain unit = linear_plant_chain(sc.chain);
  std::optional<LibraryController> library;
  if (!ctrl_in) library.emplace(sc.controller, unit);
  LinearLoop loop(sc, opt, ctrl_in ? *ctrl_in : *library, res, lean);
  const auto n_out = static_cast<std::size_t>(std::floor(opt.t_end / opt.output_dt * (1 + 1e-12))) + 1;
  if (!lean) res.trace.reserve(n_out);
  loop.run();
  res.moves = loop.generator().moves();
  const double keep_from = lean ? lean->from : -HUGE_VAL, eps = 1e-9 * std::min(opt.output_dt, sc.controller.sample_time());
  std::erase_if(res.moves, [&](const reference::Move& m) {
    return m.t_start > res.t_end_reached || (lean && m.t_start < keep_from - eps);
  });
  res.metrics = evaluate_moves(res.trace, res.moves, sc);
  if (loop.limited_samples() > 0)
    res.warnings.push_back(
        fmt::format("controller output limited (controller.saturation) for {} samples", loop.limited_samples()));
  res.stats.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
}

}  // namespace piezo::sim
