#include "sim/simulator.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <optional>
#include <cmath>
#include <optional>
#include <stdexcept>

#include <fmt/format.h>

#include "batch/random.hpp"
#include "sim/hold_cache.hpp"
#include "sim/linear_plant_simulation.hpp"
#include "sim/row_projector.hpp"
#include "units/quantity.hpp"

namespace piezo::sim {
namespace {

/// The digital side of the loop: what the MCU does at every ADC interrupt (Fig. 5.6).
class DigitalLoop {
 public:
  DigitalLoop(const Scenario& sc, const Plant& plant, SampleController& ctrl)
      : sc_(sc),
        plant_(plant),
        ctrl_(ctrl),
        gen_(sc.reference, sc.resolved_triggers(), sc.controller.sample_time()),
        noise_(sc.chain.sensor.seed),
        cmd_(sc.chain.dac_command(0.0)) {
    ctrl_.reset();
  }

  /// Executes sample n at t: ADC, reference, controller, DAC. Returns the new amplifier target
  /// (applied by the caller at the DAC update); starts the base vibration in h.
  double sample(double t, const State& y, Held& h, SimStats& st) {
    x_ref_ = gen_.sample(t);
    if (sc_.disturbance.base && h.base_t0 < 0.0) {
      const auto& b = *sc_.disturbance.base;
      if (b.start_at_release) {
        if (gen_.release_time() >= 0.0) h.base_t0 = gen_.release_time();
      } else if (t >= b.start) {
        h.base_t0 = b.start;
      }
    }
    double v_in = plant_.output(piezo::plant::kOutVadc, t, y, h);
    if (sc_.chain.sensor.enabled && sc_.chain.sensor.noise_rms > 0.0) {
      const double r = sc_.chain.divider.enabled ? sc_.chain.divider.ratio : 1.0;
      v_in += r * sc_.chain.sensor.noise_rms * noise_.normal();
    }
    v_adc_ = sc_.chain.adc.convert(v_in);
    if (gen_.controller_active()) {
      cmd_ = ctrl_.step(x_ref_, v_adc_);
      u_ = ctrl_.u();
    }
    const double cmd = cmd_;
    const auto& dac = sc_.chain.dac;
    if (dac.conv.bits > 0 && (cmd < dac.conv.v_min || cmd > dac.conv.v_max)) ++st.dac_clipped;
    v_dac_ = dac.conv.convert(cmd);
    if (v_dac_ < dac.linear_min || v_dac_ > dac.linear_max) ++st.dac_nonlinear;
    const double vin_amp = sc_.chain.amp_input(v_dac_);
    const double target = sc_.chain.amp_target(vin_amp);
    if (target != sc_.chain.amp.gain * vin_amp) ++st.amp_voltage_limited;
    ++st.samples;
    return target;
  }

  double x_ref() const { return x_ref_; }
  double x_sensed() const { return sc_.chain.position_from_adc(v_adc_); }
  double v_adc() const { return v_adc_; }
  double u() const { return u_; }
  double v_dac() const { return v_dac_; }
  const SampleController& controller() const { return ctrl_; }
  const reference::Generator& generator() const { return gen_; }

 private:
  const Scenario& sc_;
  const Plant& plant_;
  SampleController& ctrl_;
  reference::Generator gen_;
  batch::Rng noise_;  ///< portable: the same seed gives the same noise with every standard library
  double cmd_;        ///< DAC command of the last active sample (u = 0 before the first)
  double x_ref_ = 0.0, v_adc_ = 0.0, u_ = 0.0, v_dac_ = 0.0;
};

}  // namespace

/// The propagators of one plant kept across runs (MetricsRun::cache).
class RunCache {
 public:
  /// The caches for this plant (rebuilt when the plant differs from the last run's).
  void prepare(const piezo::plant::Description& d, double dt) {
    if (hold && hold->holds(d.A, d.B) && rows && rows->serves(d, dt)) return;
    rows.reset();
    hold.emplace(d.A, d.B, true);
    rows.emplace(d, *hold, dt);
  }
  std::optional<HoldCache> hold;
  std::optional<RowProjector> rows;
};

std::shared_ptr<RunCache> make_run_cache() { return std::make_shared<RunCache>(); }

std::vector<metrics::MoveMetrics> evaluate_moves(const Trace& tr, const std::vector<reference::Move>& moves,
                                                 const Scenario& sc) {
  std::vector<metrics::MoveMetrics> out;
  metrics::CurveView c{tr.t.data(), tr.x_travel.data(), tr.i.data(), tr.v_amp.data(), tr.size(), sc.actuator.R};
  if (tr.i_amp.size() == tr.size()) c.amp_current = tr.i_amp.data();
  if (tr.vc.size() == tr.size()) c.vc = tr.vc.data();  // t_discharge of every release
  if (!sc.chain.branches.empty() && tr.i_branch.size() == tr.size()) c.branch_current = tr.i_branch.data();
  for (size_t k = 0; k < moves.size(); ++k) {
    const auto& m = moves[k];
    const double t_end = k + 1 < moves.size() ? moves[k + 1].t_start : (tr.t.empty() ? m.t_start : tr.t.back());
    out.push_back(metrics::evaluate(c, m.t_start, t_end, m.x_start, m.x_end, sc.metrics, sc.hcb));
  }
  return out;
}

namespace detail {
// driven.cpp: simulate() for a scenario with a drive.
void simulate_drive(const Scenario& sc, const SimOptions& opt, SimResult& res);
}  // namespace detail

namespace {
void simulate_impl(const Scenario& sc, const SimOptions& opt, SampleController* ctrl_in, SimResult& res,
                   const MetricsRun* lean);
}  // namespace

SimResult simulate(const Scenario& sc, const SimOptions& opt) {
  SimResult r;
  simulate(sc, opt, r);
  return r;
}

void simulate(const Scenario& sc, const SimOptions& opt, SimResult& res) { simulate_impl(sc, opt, nullptr, res, nullptr); }

void simulate(const Scenario& sc, const SimOptions& opt, SampleController& ctrl, SimResult& res) {
  simulate_impl(sc, opt, &ctrl, res, nullptr);
}

void simulate(const Scenario& sc, const SimOptions& opt, SampleController* ctrl_in, SimResult& res) {
  simulate_impl(sc, opt, ctrl_in, res, nullptr);
}

void simulate(const Scenario& sc, const SimOptions& opt, SimResult& res, const MetricsRun& lean) {
  if (sc.drive) throw std::invalid_argument("a metrics-only run needs the digital loop (the scenario has a drive)");
  simulate_impl(sc, opt, nullptr, res, &lean);
}

namespace {

/// One closed-loop run of simulate(): the set-up (constructor), the per-sample step (sample(),
/// the integration of one sample interval in segments, segment()), and the finish (finish()).
/// The stages share the run's state as members.
class ClosedLoopRun {
 public:
  ClosedLoopRun(const Scenario& sc, const SimOptions& opt, SampleController* ctrl_in, SimResult& res,
                const MetricsRun* lean);
  /// The event loop: one sample after another until t_end or a stop.
  void run() {
    for (long n = 0; sample(n); ++n) {
    }
  }
  /// Moves, metrics, integrator statistics and warnings.
  void finish();

 private:
  // Switch events (ch. 7.3.2): each discharge branch closes at RELEASE + its delay; a dc_supply
  // driver's isolation switch opens at RELEASE. Scheduled once the release is known.
  struct SwitchEvent {
    double t;
    double g;       // conductance added [S]
    bool isolate;   // opens the driver's isolation switch
  };

  std::unique_ptr<Integrator> make_exact_path() const;
  void reserve_trace();
  void prepare_projector();
  bool record(double t, const State& s);
  bool diverged(double t, const State& s);
  bool h_active(const State& s) const { return plant_.has_hysteresis() && plant_.hysteresis_active(s, *held_.hyst); }
  /// A correction the exact path cannot follow: H(q) active or the spring compressed (x < 0).
  bool nonlinear_active(const State& s) const { return h_active(s) || plant_.compressed(s); }
  void apply_switches(double t);
  void schedule_switches();
  void chop(double t_n);
  /// Sample n: the digital loop, the output row, then the integration to the next sample.
  /// Returns false when the run stops.
  bool sample(long n);
  /// Integrates [t_n, t_next] in segments; false when it failed.
  bool integrate(double t_n, double t_next);
  /// One segment [t_seg, t_stop] on `in`: outputs on the grid, then the stop. Returns the first
  /// time at which the exact path finds a current limit, a switch or H(q) active (then nothing
  /// of it is recorded beyond that row), or a negative value.
  double segment(Integrator& in, Jump j, bool check, double t_seg, double t_stop);
  /// The same for metrics-only rows by projection (RowProjector) on the exact path.
  double segment_projected(Integrator& in, bool check, double t_seg, double t_stop);
  /// One past the last output row before t_stop (and not after t_end), from k_out_.
  long rows_end(double t_stop) const;
  /// The rows k_out_ .. k1 - 1 of a segment anchored at t_seg (state y_, input u0) as one block
  /// (the first row j0 output steps after the anchor) or row by row; the time of the first row
  /// at a current limit when `check` (rows up to it recorded), else -1.
  double block_rows(bool check, double t_seg, const InputVector& u0, long j0, long k1);
  double rows_one_by_one(bool check, double t_seg, const InputVector& u0, long k1);
  /// The segment on the current integrator; the exact path hands over to CVODE (auto) or
  /// refuses (exact). False when the run stops.
  bool run_segment(Jump jump, double t_seg, double t_stop);

  const Scenario& sc_;
  const SimOptions& opt_;
  SimResult& res_;
  const MetricsRun* lean_;
  const Plant plant_;
  const IntegratorKind kind_;
  // auto: both; the exact path while no current limit is active (checked at every output row and
  // every stop), CVODE from the start of an interval in which one becomes active.
  RunCache* cache_;
  std::unique_ptr<Integrator> exact_, cvode_;
  bool check_limits_;
  bool on_cvode_, cvode_fresh_ = true;
  std::optional<LibraryController> library_;
  DigitalLoop loop_;
  const double Ts_, tau_, dt_, t_end_;  // tau: DAC update after the ADC sample
  long n_out_;
  // A metrics-only run keeps the rows from lean->from on (reserved once per result buffer).
  double keep_from_;
  bool watch_missed_ = false;
  double eps_keep_;
  // Metrics-only rows on the exact path by projection (RowProjector), where a row depends on
  // nothing but the segment's anchor: held inputs (no force ramp, no base vibration), constant
  // current limits (no envelope, chopping or output inductance), no branches or supply switch.
  std::optional<HoldCache> own_hold_;
  std::optional<RowProjector> own_rows_;
  RowProjector* rows_ = nullptr;
  double i_hi_ = HUGE_VAL, i_lo_ = -HUGE_VAL;  // constant where the projector runs
  std::vector<double> scratch_;                // a block's currents
  // The current check of the last row recorded (at t with the held target v), for the segment
  // that starts there (projector runs only; not valid when the current was NaN).
  struct StartCheck {
    double t = NAN, v = NAN;
    bool limited = false, valid = false;
  } start_check_;
  // Force breakpoints are extra events (the integrator restarts there too).
  std::vector<double> breaks_;
  std::size_t ib_ = 0;
  State y_;
  Held held_;
  double x_lim_, v_lim_, u_lim_;
  std::vector<SwitchEvent> sw_;
  std::size_t isw_ = 0;
  bool sw_scheduled_;
  // Switches due at t act from t on (rows at t show the state after them, right-continuous).
  double eps_sw_;
  double t_neg_ = NAN;  // since when the amplifier sinks (chopping)
  long k_out_ = 0;      // next output index
  double eps_t_;
  double pending_ = 0.0, t_pending_ = HUGE_VAL;  // DAC update waiting for t_n + tau
  Held last_{NAN, 0.0, 0.0, NAN};                // held input of the last integrator reset
  bool at_break_ = false;
};

std::unique_ptr<Integrator> ClosedLoopRun::make_exact_path() const {
  if (kind_ == IntegratorKind::cvode) return nullptr;
  return cache_ ? make_exact(plant_, sc_, *cache_->hold) : make_exact(plant_, sc_);
}

ClosedLoopRun::ClosedLoopRun(const Scenario& sc, const SimOptions& opt, SampleController* ctrl_in, SimResult& res,
                             const MetricsRun* lean)
    : sc_(sc),
      opt_(opt),
      res_(res),
      lean_(lean),
      plant_(sc),
      kind_(opt.integrator),
      cache_(lean && lean->cache ? lean->cache.get() : nullptr),
      check_limits_((kind_ == IntegratorKind::exact || kind_ == IntegratorKind::auto_) &&
                    (plant_.has_current_limit() || !sc.chain.branches.empty() ||
                     sc.chain.driver == chain::DriverKind::dc_supply || plant_.has_hysteresis() ||
                     plant_.has_asymmetry())),
      on_cvode_(kind_ == IntegratorKind::cvode || kind_ == IntegratorKind::rk4),
      library_(ctrl_in ? std::nullopt : std::optional<LibraryController>(std::in_place, sc.controller, sc.chain)),
      loop_(sc, plant_, ctrl_in ? *ctrl_in : *library_),
      Ts_(sc.controller.sample_time()),
      tau_(sc.controller.computation_delay()),
      dt_(opt.output_dt),
      t_end_(opt.t_end),
      n_out_(static_cast<long>(std::floor(t_end_ / dt_ * (1 + 1e-12))) + 1),
      keep_from_(lean ? lean->from : -HUGE_VAL),
      eps_keep_(1e-9 * std::min(dt_, Ts_)),
      y_(plant_.initial_state()),
      x_lim_(opt.divergence_factor * sc.actuator.stroke),
      v_lim_(1e3 * std::max(std::fabs(sc.actuator.v_max), std::fabs(sc.actuator.v_min))),
      u_lim_(1e6 * std::max(sc.chain.x_max, sc.actuator.stroke)),
      sw_scheduled_(sc.chain.branches.empty() && sc.chain.driver == chain::DriverKind::amplifier),
      eps_sw_(1e-9 * std::min(opt.output_dt, sc.controller.sample_time())),
      eps_t_(1e-9 * std::min(dt_, Ts_)) {
  if (cache_) cache_->prepare(plant_.description(), opt.output_dt);
  exact_ = make_exact_path();
  // auto without H(q): CVODE is made at the first hand-over (most runs of a tune never need it).
  cvode_ = kind_ == IntegratorKind::rk4 ? make_fixed_rk4(plant_, opt.max_step)
           : kind_ == IntegratorKind::cvode || (kind_ == IntegratorKind::auto_ && plant_.has_hysteresis())
               ? make_cvode(plant_, opt)
               : nullptr;
  reserve_trace();
  prepare_projector();
  breaks_ = sc.disturbance.force ? sc.disturbance.force->breakpoints() : std::vector<double>{};
  std::sort(breaks_.begin(), breaks_.end());
  // H(q): CVODE follows the element modes (the exact path runs only while H stays 0 and every
  // element sticks, in the history's state).
  if (plant_.has_hysteresis())
    held_.hyst = cvode_ && cvode_->hysteresis() ? cvode_->hysteresis() : &plant_.initial_hysteresis();
}

void ClosedLoopRun::reserve_trace() {
  if (!lean_) {
    res_.trace.reserve(static_cast<size_t>(n_out_));
    return;
  }
  const double kept = std::max(0.0, std::min(static_cast<double>(n_out_), (t_end_ - keep_from_) / dt_ + 2.0));
  for (auto* c : {&res_.trace.t, &res_.trace.x_travel, &res_.trace.i, &res_.trace.v_amp, &res_.trace.vc,
                  &res_.trace.i_amp, &res_.trace.i_branch})
    c->reserve(static_cast<size_t>(kept));
}

void ClosedLoopRun::prepare_projector() {
  const auto& sc = sc_;
  if (lean_ && exact_ && !sc.disturbance.base &&
      !(sc.disturbance.force && !sc.disturbance.force->piecewise_constant()) && sc.chain.amp.envelope.empty() &&
      sc.chain.amp.chop_slew == 0.0 && !plant_.description().active[piezo::plant::kIout] && sc.chain.branches.empty() &&
      sc.chain.driver == chain::DriverKind::amplifier && !plant_.has_hysteresis() && !plant_.has_asymmetry()) {
    if (cache_) {
      rows_ = &*cache_->rows;
    } else {
      own_hold_.emplace(plant_.description().A, plant_.description().B, false);
      rows_ = &own_rows_.emplace(plant_.description(), *own_hold_, opt_.output_dt);
    }
  }
  const std::pair<double, double> limits0 = sc.chain.amp.limits_at(0.0);
  i_hi_ = limits0.first;
  i_lo_ = limits0.second;
}

bool ClosedLoopRun::record(double t, const State& s) {  // true: the current is at a limit
  auto& tr = res_.trace;
  namespace pl = piezo::plant;
  const auto& d = plant_.description();
  const InputVector u = plant_.input(t, held_);
  bool limited = false;
  const double I_amp = held_.isolated ? 0.0 : plant_.current(s, u, 0.0, &limited, held_.sink_cap, held_.hyst);
  const double I_br = held_.g_branch * s[kVc];
  if (limited) ++res_.stats.current_limited;
  if (rows_) start_check_ = {t, held_.v, limited, !std::isnan(I_amp)};
  if (lean_) {  // metrics-only: the columns metrics::evaluate reads, from keep_from on
    if (t < keep_from_ - eps_keep_) return limited;
    const double va = d.output(pl::kOutVamp, s, u);
    const double travel = d.output(pl::kOutTravel, s, u);
    tr.t.push_back(t);
    tr.x_travel.push_back(travel);
    tr.v_amp.push_back(va);
    tr.vc.push_back(s[kVc]);
    tr.i.push_back(I_amp - I_br);
    tr.i_amp.push_back(I_amp);
    tr.i_branch.push_back(I_br);
    if (lean_->watch && lean_->watch->feed(t, travel)) watch_missed_ = true;
    return limited;
  }
  const double va = d.output(pl::kOutVamp, s, u);
  tr.t.push_back(t);
  tr.x_ref.push_back(loop_.x_ref());
  tr.x.push_back(s[kPos]);
  tr.x_travel.push_back(d.output(pl::kOutTravel, s, u));
  tr.v.push_back(s[kVel]);
  tr.x_sensed.push_back(loop_.x_sensed());
  tr.v_sensor.push_back(d.output(pl::kOutVsensor, s, u));
  tr.v_adc.push_back(loop_.v_adc());
  tr.u.push_back(loop_.u());
  tr.v_dac.push_back(loop_.v_dac());
  tr.v_amp.push_back(va);
  tr.vc.push_back(s[kVc]);
  tr.i.push_back(I_amp - I_br);
  tr.p.push_back(va * I_amp);
  tr.f_ext.push_back(u[pl::kInForce]);
  tr.i_amp.push_back(I_amp);
  tr.i_branch.push_back(I_br);
  return limited;
}

bool ClosedLoopRun::diverged(double t, const State& s) {
  std::string why;
  if (!s.allFinite()) why = "the state is not finite";
  else if (std::fabs(s[kPos]) > x_lim_)
    why = fmt::format("|x| = {} exceeds {:g} x stroke", units::format(std::fabs(s[kPos]), "m"), opt_.divergence_factor);
  else if (std::fabs(s[kVc]) > v_lim_) why = fmt::format("|Vc| = {}", units::format(std::fabs(s[kVc]), "V"));
  else if (std::fabs(loop_.controller().raw_output()) > u_lim_) why = "the controller output grows without bound";
  if (why.empty()) return false;
  res_.status = Status::diverged;
  res_.message = fmt::format("diverged at t = {}: {}", units::format(t, "s"), why);
  return true;
}

void ClosedLoopRun::apply_switches(double t) {
  while (isw_ < sw_.size() && sw_[isw_].t <= t + eps_sw_) {
    held_.g_branch += sw_[isw_].g;
    held_.isolated = held_.isolated || sw_[isw_].isolate;
    ++isw_;
  }
}

void ClosedLoopRun::schedule_switches() {
  if (sw_scheduled_ || loop_.generator().release_time() < 0.0) return;
  const double t_rel = loop_.generator().release_time();
  for (const auto& b : sc_.chain.branches) sw_.push_back({t_rel + b.delay, 1.0 / b.resistance, false});
  if (sc_.chain.driver == chain::DriverKind::dc_supply) sw_.push_back({t_rel, 0.0, true});
  std::stable_sort(sw_.begin(), sw_.end(), [](const SwitchEvent& a, const SwitchEvent& b) { return a.t < b.t; });
  sw_scheduled_ = true;
}

void ClosedLoopRun::chop(double t_n) {
  if (!(sc_.chain.amp.chop_slew > 0.0) || held_.isolated) return;  // ch. 7.3.1 chopping, checked once per sample
  // Linearised slew as in Fig. 7.4: |I| over the time since the current turned negative.
  const double I = plant_.current(t_n, y_, held_);
  const auto& a = sc_.chain.amp;
  if (I >= 0.0) {
    held_.sink_cap = HUGE_VAL;
    t_neg_ = NAN;
  } else {
    if (std::isnan(t_neg_)) t_neg_ = t_n;
    const double onset = a.chop_onset * (a.i_sink_max > 0.0 ? a.i_sink_max : HUGE_VAL);
    if (!std::isfinite(held_.sink_cap) && t_n > t_neg_ && -I >= onset && -I / (t_n - t_neg_) > a.chop_slew) {
      held_.sink_cap = a.chop_fraction * -I;
      ++res_.stats.chops;
    }
  }
}

bool ClosedLoopRun::sample(long n) {
  const double t_n = static_cast<double>(n) * Ts_;
  if (t_n > t_end_ + eps_t_) return false;
  if (t_pending_ <= t_n + eps_t_) {  // tau = Ts: the update of sample n-1 lands on t_n
    held_.v = pending_;
    t_pending_ = HUGE_VAL;
  }
  const double target = loop_.sample(t_n, y_, held_, res_.stats);
  if (tau_ > 0.0) {
    pending_ = target;
    t_pending_ = t_n + tau_;
  } else {
    held_.v = target;
  }
  schedule_switches();
  apply_switches(t_n);
  chop(t_n);
  // The output row at a sample instant shows the values after the sample (right-continuous).
  if (std::fabs(static_cast<double>(k_out_) * dt_ - t_n) <= eps_t_) {
    record(t_n, y_);
    ++k_out_;
  }
  res_.t_end_reached = t_n;
  if (diverged(t_n, y_)) return false;
  const double t_next = std::min(static_cast<double>(n + 1) * Ts_, t_end_);
  if (t_next <= t_n + eps_t_) return false;
  if (!integrate(t_n, t_next)) return false;
  res_.t_end_reached = t_next;
  if (watch_missed_) {
    res_.status = Status::stopped;
    res_.message = fmt::format("stopped at t = {}: {} limit missed", units::format(t_next, "s"), lean_->watch->which());
    return false;
  }
  if (t_next >= t_end_ - eps_t_ && t_next < static_cast<double>(n + 1) * Ts_ - eps_t_) {
    // t_end is not a sample instant: close the trace there.
    if (std::fabs(static_cast<double>(k_out_) * dt_ - t_next) <= eps_t_) record(t_next, y_);
    return false;
  }
  return true;
}

bool ClosedLoopRun::integrate(double t_n, double t_next) {
  // Integrate [t_n, t_next] in segments split at force breakpoints and at the DAC update;
  // never past an event. A segment start is a discontinuity only if the plant's input jumps.
  double t_seg = t_n;
  at_break_ = false;
  while (t_seg < t_next - eps_t_) {
    if (t_pending_ <= t_seg + eps_t_) {
      held_.v = pending_;
      t_pending_ = HUGE_VAL;
    }
    apply_switches(t_seg);
    const bool switched =
        held_.g_branch != last_.g_branch || held_.isolated != last_.isolated || held_.sink_cap != last_.sink_cap;
    const Jump jump = at_break_ || switched || held_.base_t0 != last_.base_t0 || std::isnan(last_.v) ? Jump::other
                      : held_.v != last_.v                                                       ? Jump::target
                                                                                                 : Jump::none;
    last_ = held_;
    while (ib_ < breaks_.size() && breaks_[ib_] <= t_seg + eps_t_) ++ib_;
    double t_stop = t_next;
    at_break_ = false;
    if (ib_ < breaks_.size() && breaks_[ib_] < t_stop - eps_t_) {
      t_stop = breaks_[ib_];
      at_break_ = true;
    }
    if (t_pending_ < t_stop - eps_t_) {
      t_stop = t_pending_;
      at_break_ = false;
    }
    if (isw_ < sw_.size() && sw_[isw_].t < t_stop - eps_t_) {
      t_stop = sw_[isw_].t;
      at_break_ = false;
    }
    if (!run_segment(jump, t_seg, t_stop)) return false;
    t_seg = t_stop;
  }
  return true;
}

bool ClosedLoopRun::run_segment(Jump jump, double t_seg, double t_stop) {
  try {
    if (!on_cvode_) {
      const State y0 = y_;
      const long k0 = k_out_, limited0 = res_.stats.current_limited;
      const std::size_t rows0 = res_.trace.size();
      const double t_hit = segment(*exact_, jump, check_limits_, t_seg, t_stop);
      if (t_hit < 0.0) ++res_.stats.segments_exact;  // counted where its rows are kept
      if (t_hit >= 0.0) {  // nothing of this interval is kept from the exact path
        k_out_ = k0;
        res_.trace.truncate(rows0);
        res_.stats.current_limited = limited0;
      }
      if (t_hit >= 0.0 && kind_ == IntegratorKind::exact) {
        res_.status = Status::refused;
        res_.message = fmt::format(
            "{} at t = {}; the exact path cannot follow it (simulation.integrator: cvode or auto)",
            held_.g_branch > 0.0 ? "a discharge branch closes"
            : held_.isolated     ? "the driver's isolation switch opens"
            : h_active(y_)       ? "the hysteresis voltage H(q) becomes active"
            : plant_.compressed(y_) ? "the spring enters its compression side x < 0 (actuator.k_compression)"
                                 : "the amplifier current limit becomes active",
            units::format(t_hit, "s"));
        return false;
      }
      if (t_hit >= 0.0) {  // auto: hand the whole interval over to CVODE
        if (!cvode_) cvode_ = make_cvode(plant_, opt_);
        y_ = y0;
        on_cvode_ = true;
        cvode_fresh_ = true;
        ++res_.stats.handovers;
      }
    }
    if (on_cvode_) {
      segment(*cvode_, cvode_fresh_ ? Jump::other : jump, false, t_seg, t_stop);
      cvode_fresh_ = false;
      ++res_.stats.segments_cvode;
      // auto: back to the exact path once an interval ends with the limits inactive.
      if (kind_ == IntegratorKind::auto_ && plant_.mode_of(t_stop, y_, held_) == AmpMode::free && held_.g_branch == 0.0 &&
          !held_.isolated && !plant_.has_hysteresis() && !plant_.compressed(y_))
        on_cvode_ = false;
    }
  } catch (const std::runtime_error& e) {
    res_.status = Status::diverged;
    res_.message = fmt::format("stopped at t = {}: {}", units::format(t_seg, "s"), e.what());
    return false;
  }
  return true;
}

double ClosedLoopRun::segment(Integrator& in, Jump j, bool check, double t_seg, double t_stop) {
  in.reset(t_seg, y_, held_, t_stop, j);
  if (rows_ && &in == exact_.get()) {
    // The row just recorded at t_seg computed this current check already (the same state and
    // input: no branches, switches, H(q) or second spring slope where the projector runs).
    const StartCheck c = start_check_;
    start_check_.valid = false;
    const bool same = c.valid && c.t == t_seg && c.v == held_.v;
    if (check && (same ? c.limited : plant_.current_limited(t_seg, y_, held_))) return t_seg;
    return segment_projected(in, check, t_seg, t_stop);
  }
  if (check && (plant_.current_limited(t_seg, y_, held_) || held_.g_branch > 0.0 || held_.isolated ||
                nonlinear_active(y_)))
    return t_seg;
  for (;;) {
    const double t_o = static_cast<double>(k_out_) * dt_;
    if (t_o >= t_stop - eps_t_ || t_o > t_end_ + eps_t_) break;
    in.advance(t_o, y_);
    const bool limited = record(t_o, y_);  // the caller drops the row if it hands over
    ++k_out_;
    if (check && (limited || nonlinear_active(y_))) return t_o;
  }
  in.advance(t_stop, y_);
  if (check && (plant_.current_limited(t_stop, y_, held_) || nonlinear_active(y_))) return t_stop;
  return -1.0;
}

long ClosedLoopRun::rows_end(double t_stop) const {
  // One past the last output row of the segment: rows t_o < t_stop and t_o <= t_end (both
  // monotone in the index), from a guess corrected by at most a step or two.
  auto inside = [&](long k) {
    const double t_o = static_cast<double>(k) * dt_;
    return t_o < t_stop - eps_t_ && t_o <= t_end_ + eps_t_;
  };
  long k1 = std::max(k_out_, static_cast<long>(std::min(t_stop, t_end_) / dt_));
  while (k1 > k_out_ && !inside(k1 - 1)) --k1;
  while (inside(k1)) ++k1;
  return k1;
}

double ClosedLoopRun::segment_projected(Integrator& in, bool check, double t_seg, double t_stop) {
  const InputVector u0 = plant_.input(t_seg, held_);
  const long k1 = rows_end(t_stop);
  if (k1 > k_out_) {
    // Rows on the grid j0, j0 + 1, ... output steps after the anchor: one block; others row by row.
    const double q = (static_cast<double>(k_out_) * dt_ - t_seg) / dt_;
    const long j0 = q > -0.5 ? static_cast<long>(q + 0.5) : -1;  // the nearest index (no libm call)
    const bool on_grid = std::fabs(q - static_cast<double>(j0)) <= 1e-9 * std::max(1.0, q) && j0 >= 0 &&
                         k1 - k_out_ <= RowProjector::kMaxBlockRows;
    const double t_hit = on_grid ? block_rows(check, t_seg, u0, j0, k1) : rows_one_by_one(check, t_seg, u0, k1);
    if (t_hit >= 0.0) return t_hit;
  }
  in.advance(t_stop, y_);
  if (check && plant_.current_limited(t_stop, y_, held_)) return t_stop;
  return -1.0;
}

double ClosedLoopRun::block_rows(bool check, double t_seg, const InputVector& u0, long j0, long k1) {
  const long k0 = k_out_, m = k1 - k0;
  const RowProjector::Block& b = rows_->block(j0, m, k0, t_seg);
  RowProjector::Z z;
  for (int c = 0; c < kStates; ++c) z[static_cast<std::size_t>(c)] = y_[c];
  for (int c = 0; c < kInputs; ++c) z[static_cast<std::size_t>(kStates + c)] = u0[c];
  auto t_row = [&](long r) { return static_cast<double>(k0 + r) * dt_; };
  long r_keep = 0;  // the first kept row (keep_from_ lies in one segment of the run)
  if (t_row(m - 1) < keep_from_ - eps_keep_) r_keep = m;
  else
    while (t_row(r_keep) < keep_from_ - eps_keep_) ++r_keep;
  // The current of every row that is checked or kept; the first row at a limit ends the segment
  // when the limits are checked (the caller drops its rows and hands over).
  if (scratch_.size() < static_cast<std::size_t>(m)) scratch_.resize(static_cast<std::size_t>(m));
  double* I = scratch_.data();
  const long r_cur = check ? 0 : r_keep;
  b.eval(RowProjector::current, z, r_cur, m, I + r_cur);
  long r_hit = m, n_limited = 0;
  for (long r = r_cur; r < m; ++r)
    if (I[r] > i_hi_ || I[r] < i_lo_) {
      ++n_limited;
      if (check) {
        r_hit = r;
        break;
      }
    }
  res_.stats.current_limited += n_limited;
  const long r_end = r_hit < m ? r_hit + 1 : m;
  if (r_end > r_keep) {
    // No branches where the projector runs: i_amp = i and the branch columns (vc, i_branch) are
    // not read by the metrics, so four columns suffice.
    auto& tr = res_.trace;
    const std::size_t n0 = tr.size(), n = static_cast<std::size_t>(r_end - r_keep);
    for (auto* c : {&tr.t, &tr.x_travel, &tr.v_amp, &tr.i}) c->resize(n0 + n);
    double* x = tr.x_travel.data() + n0;
    b.eval(RowProjector::travel, z, r_keep, r_end, x);
    b.eval(RowProjector::v_amp, z, r_keep, r_end, tr.v_amp.data() + n0);
    std::copy(I + r_keep, I + r_end, tr.i.data() + n0);
    double* t = tr.t.data() + n0;
    for (long r = r_keep; r < r_end; ++r) t[r - r_keep] = t_row(r);
    if (lean_->watch)
      for (std::size_t r = 0; r < n; ++r)
        if (lean_->watch->feed(t[r], x[r])) watch_missed_ = true;
  }
  k_out_ = k0 + r_end;
  return r_hit < m ? t_row(r_hit) : -1.0;
}

double ClosedLoopRun::rows_one_by_one(bool check, double t_seg, const InputVector& u0, long k1) {
  for (; k_out_ < k1;) {
    const double t_o = static_cast<double>(k_out_) * dt_;
    const bool keep = t_o >= keep_from_ - eps_keep_;
    if (!keep && check) {  // only the limit check: the current alone
      const double I = rows_->current_at(t_o - t_seg, y_, u0);
      const bool limited = I > i_hi_ || I < i_lo_;
      if (limited) ++res_.stats.current_limited;
      ++k_out_;
      if (limited) return t_o;
    } else if (keep) {
      const RowProjector::Out o = rows_->at(t_o - t_seg, y_, u0);
      const bool limited = o[1] > i_hi_ || o[1] < i_lo_;
      if (limited) ++res_.stats.current_limited;
      auto& tr = res_.trace;
      tr.t.push_back(t_o);
      tr.x_travel.push_back(o[0]);
      tr.v_amp.push_back(o[2]);
      tr.i.push_back(o[1]);
      if (lean_->watch && lean_->watch->feed(t_o, o[0])) watch_missed_ = true;
      ++k_out_;
      if (check && limited) return t_o;
    } else {
      ++k_out_;
    }
  }
  return -1.0;
}

void ClosedLoopRun::finish() {
  res_.moves = loop_.generator().moves();
  // Only moves that started within the run are reported.
  std::erase_if(res_.moves, [&](const reference::Move& m) {
    return m.t_start > res_.t_end_reached || (lean_ && m.t_start < keep_from_ - eps_keep_);
  });
  res_.metrics = evaluate_moves(res_.trace, res_.moves, sc_);
  for (const auto* in : {exact_.get(), cvode_.get()}) {
    if (!in) continue;
    const IntegratorStats s = in->stats();
    auto& t = res_.stats.integrator;
    t.steps += s.steps, t.rhs_evals += s.rhs_evals, t.jac_evals += s.jac_evals;
    t.error_test_fails += s.error_test_fails, t.restarts += s.restarts, t.lin_setups += s.lin_setups;
    t.limit_corners += s.limit_corners;
    t.slip_changes += s.slip_changes;
    t.spring_changes += s.spring_changes;
  }
  if (res_.stats.current_limited > 0)
    res_.warnings.push_back(fmt::format("amplifier at its current limit for {} output rows", res_.stats.current_limited));
  if (res_.stats.amp_voltage_limited > 0)
    res_.warnings.push_back(fmt::format("amplifier output clipped to its voltage range for {} samples",
                                        res_.stats.amp_voltage_limited));
  if (res_.stats.dac_clipped > 0)
    res_.warnings.push_back(fmt::format("DAC command outside its range for {} samples", res_.stats.dac_clipped));
}

void simulate_impl(const Scenario& sc, const SimOptions& opt, SampleController* ctrl_in, SimResult& res,
                   const MetricsRun* lean) {
  const auto wall0 = std::chrono::steady_clock::now();
  opt.validate(sc.controller.sample_time());
  res.status = Status::ok;
  res.message.clear();
  res.warnings.clear();
  res.stats = {};
  res.t_end_reached = 0.0;
  res.trace.clear();
  res.integrator = {integrator_name(opt.integrator), integrator_name(opt.integrator)};
  if (sc.linear_plant) {  // a tf / zpk / ss / expr plant: its own engine (linear_plant_simulation.cpp)
    res.integrator.used = "exact";  // exact ZOH between events whatever the option says
    simulate_linear_plant(sc, opt, ctrl_in, res, lean);
    return;
  }
  if (sc.drive) {
    detail::simulate_drive(sc, opt, res);
  } else {
    ClosedLoopRun run(sc, opt, ctrl_in, res, lean);
    run.run();
    run.finish();
    if (opt.integrator == IntegratorKind::auto_)
      res.integrator.used = res.stats.segments_cvode == 0 ? "exact" : res.stats.segments_exact == 0 ? "cvode" : "exact+cvode";
  }
  res.stats.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
}
}  // namespace

}  // namespace piezo::sim
