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
    x_sensed_ = sc_.chain.position_from_adc(v_adc_);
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
  double x_sensed() const { return x_sensed_; }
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
  double x_ref_ = 0.0, x_sensed_ = 0.0, v_adc_ = 0.0, u_ = 0.0, v_dac_ = 0.0;
};

/// Metrics-only rows on the exact path (MetricsRun): travel, current, V_amp and Vc at an offset
/// h from a segment's anchor as rows of the output matrix times the propagators,
/// P(h) = C_sel Phi(h) and Q(h) = C_sel Gamma(h) + D_sel, cached per offset: four dot products a
/// row instead of a state propagation and four outputs. The same numbers as the full run's rows
/// to rounding (the state itself is propagated by the integrator, from the same anchor).
class RowProjector {
 public:
  static constexpr int kRows = 4;  // travel, current, v_amp, vc
  using Rows = Eigen::Matrix<double, kRows, piezo::plant::kStates, Eigen::RowMajor>;
  using Feed = Eigen::Matrix<double, kRows, piezo::plant::kInputs, Eigen::RowMajor>;
  using Out = Eigen::Matrix<double, kRows, 1>;
  struct Entry {
    double h;
    Rows p;
    Feed q;
  };

  /// `cache` holds the plant's propagators (it outlives the projector).
  RowProjector(const piezo::plant::Description& d, HoldCache& cache, double dt) : cache_(cache), dt_(dt) {
    by_step_.fill(-1);
    entries_.reserve(HoldCache::kSize);
    namespace pl = piezo::plant;
    const int which[kRows] = {pl::kOutTravel, pl::kOutCurrent, pl::kOutVamp, pl::kOutVc};
    for (int r = 0; r < kRows; ++r) {
      c_.row(r) = d.C.row(which[r]);
      d_.row(r) = d.D.row(which[r]);
    }
  }

  /// True when built for this description's outputs.
  bool serves(const piezo::plant::Description& d, double dt) const {
    if (dt != dt_) return false;
    namespace pl = piezo::plant;
    const int which[kRows] = {pl::kOutTravel, pl::kOutCurrent, pl::kOutVamp, pl::kOutVc};
    for (int r = 0; r < kRows; ++r)
      if (c_.row(r) != d.C.row(which[r]) || d_.row(r) != d.D.row(which[r])) return false;
    return true;
  }

  /// The current alone at offset h (a row that is only checked against the current limits).
  double current_at(double h, const State& y0, const InputVector& u0) {
    if (h <= 0.0) return c_.row(1).dot(y0) + d_.row(1).dot(u0);
    const Entry& e = get(h);
    return e.p.row(1).dot(y0) + e.q.row(1).dot(u0);
  }

  /// The four outputs at offset h >= 0 from the anchor (y0, u0).
  Out at(double h, const State& y0, const InputVector& u0) {
    if (h <= 0.0) return c_ * y0 + d_ * u0;
    const Entry& e = get(h);
    return e.p * y0 + e.q * u0;
  }

 private:
  const Entry& get(double h) {
    // Offsets that are whole output steps (the usual case: rows on the sample grid) are looked
    // up by their index; others by value.
    const double q = dt_ > 0 ? h / dt_ : -1.0;
    if (q >= 0.0 && q < static_cast<double>(kIndexed)) {
      const auto i = static_cast<std::size_t>(q + 0.5);
      if (std::fabs(q - static_cast<double>(i)) <= 1e-9 * std::max(1.0, q)) {
        if (by_step_[i] < 0) by_step_[i] = static_cast<long>(&find_or_add(h) - entries_.data());
        const Entry& e = entries_[static_cast<std::size_t>(by_step_[i])];
        if (HoldCache::same_step(e.h, h)) return e;
      }
    }
    return find_or_add(h);
  }

  const Entry& find_or_add(double h) {
    auto same = [h](const Entry& e) { return HoldCache::same_step(e.h, h); };
    if (last_ + 1 < entries_.size() && same(entries_[last_ + 1])) return entries_[++last_];
    if (last_ < entries_.size() && same(entries_[last_])) return entries_[last_];
    for (std::size_t i = 0; i < entries_.size(); ++i)
      if (same(entries_[i])) return entries_[last_ = i];
    const HoldCache::Entry& z = cache_.get(h);
    if (entries_.size() >= HoldCache::kSize) {  // evicting moves the entries: forget the index
      entries_.erase(entries_.begin());
      by_step_.fill(-1);
    }
    entries_.push_back({h, c_ * z.phi, c_ * z.gam + d_});
    last_ = entries_.size() - 1;
    return entries_.back();
  }

  static constexpr std::size_t kIndexed = 64;
  HoldCache& cache_;
  double dt_ = 0.0;  ///< the output grid step the index counts in
  Rows c_;
  Feed d_;
  std::vector<Entry> entries_;
  std::array<long, kIndexed> by_step_{};
  std::size_t last_ = 0;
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
void simulate_impl(const Scenario& sc, const SimOptions& opt, SampleController* ctrl_in, SimResult& res,
                   const MetricsRun* lean) {
  const auto wall0 = std::chrono::steady_clock::now();
  if (sc.linear_plant)
    throw std::invalid_argument(fmt::format("plant: a linear plant (type {}) is analysed and tuned, not co-simulated; the "
                                            "co-simulation runs the physical actuator and chain",
                                            sc.linear_plant->type));
  opt.validate(sc.controller.sample_time());
  res.status = Status::ok;
  res.message.clear();
  res.warnings.clear();
  res.stats = {};
  res.t_end_reached = 0.0;
  res.trace.clear();
  if (sc.drive) {
    detail::simulate_drive(sc, opt, res);
    res.stats.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    return;
  }
  const Plant plant(sc);
  const IntegratorKind kind = opt.integrator;
  // auto: both; the exact path while no current limit is active (checked at every output row and
  // every stop), CVODE from the start of an interval in which one becomes active.
  RunCache* cache = lean && lean->cache ? lean->cache.get() : nullptr;
  if (cache) cache->prepare(plant.description(), opt.output_dt);
  std::unique_ptr<Integrator> exact = kind == IntegratorKind::cvode ? nullptr
                                      : cache                       ? make_exact(plant, sc, *cache->hold)
                                                                    : make_exact(plant, sc);
  std::unique_ptr<Integrator> cvode = kind == IntegratorKind::rk4     ? make_fixed_rk4(plant, opt.max_step)
                                      : kind != IntegratorKind::exact ? make_cvode(plant, opt)
                                                                      : nullptr;
  const bool check_limits = (kind == IntegratorKind::exact || kind == IntegratorKind::auto_) &&
                            (plant.has_current_limit() || !sc.chain.branches.empty() ||
                             sc.chain.driver == chain::DriverKind::dc_supply || plant.has_hysteresis());
  bool on_cvode = kind == IntegratorKind::cvode || kind == IntegratorKind::rk4, cvode_fresh = true;
  std::optional<LibraryController> library;
  if (!ctrl_in) library.emplace(sc.controller, sc.chain);
  DigitalLoop loop(sc, plant, ctrl_in ? *ctrl_in : *library);

  const double Ts = sc.controller.sample_time();
  const double tau = sc.controller.computation_delay();  // DAC update after the ADC sample
  const double dt = opt.output_dt;
  const double t_end = opt.t_end;
  const auto n_out = static_cast<long>(std::floor(t_end / dt * (1 + 1e-12))) + 1;
  // A metrics-only run keeps the rows from lean->from on (reserved once per result buffer).
  const double keep_from = lean ? lean->from : -HUGE_VAL;
  if (!lean) res.trace.reserve(static_cast<size_t>(n_out));
  else {
    const double kept = std::max(0.0, std::min(static_cast<double>(n_out), (t_end - keep_from) / dt + 2.0));
    for (auto* c : {&res.trace.t, &res.trace.x_travel, &res.trace.i, &res.trace.v_amp, &res.trace.vc,
                    &res.trace.i_amp, &res.trace.i_branch})
      c->reserve(static_cast<size_t>(kept));
  }
  bool watch_missed = false;
  const double eps_keep = 1e-9 * std::min(dt, Ts);
  // Metrics-only rows on the exact path by projection (RowProjector), where a row depends on
  // nothing but the segment's anchor: held inputs (no force ramp, no base vibration), constant
  // current limits (no envelope, chopping or output inductance), no branches or supply switch.
  std::optional<HoldCache> own_hold;
  std::optional<RowProjector> own_rows;
  RowProjector* rows = nullptr;
  if (lean && exact && !sc.disturbance.base &&
      !(sc.disturbance.force && !sc.disturbance.force->piecewise_constant()) && sc.chain.amp.envelope.empty() &&
      sc.chain.amp.chop_slew == 0.0 && !plant.description().active[piezo::plant::kIout] && sc.chain.branches.empty() &&
      sc.chain.driver == chain::DriverKind::amplifier && !plant.has_hysteresis()) {
    if (cache) {
      rows = &*cache->rows;
    } else {
      own_hold.emplace(plant.description().A, plant.description().B, false);
      rows = &own_rows.emplace(plant.description(), *own_hold, opt.output_dt);
    }
  }
  const std::pair<double, double> limits0 = sc.chain.amp.limits_at(0.0);  // constant where the projector runs
  const double i_hi = limits0.first, i_lo = limits0.second;

  // Force breakpoints are extra events (the integrator restarts there too).
  std::vector<double> breaks = sc.disturbance.force ? sc.disturbance.force->breakpoints() : std::vector<double>{};
  std::sort(breaks.begin(), breaks.end());
  size_t ib = 0;

  State y = plant.initial_state();
  Held held;
  // H(q): CVODE follows the element modes (the exact path runs only while H stays 0 and every
  // element sticks, in the history's state).
  if (plant.has_hysteresis()) held.hyst = cvode && cvode->hysteresis() ? cvode->hysteresis() : &plant.initial_hysteresis();
  auto h_active = [&](const State& s) { return plant.has_hysteresis() && plant.hysteresis_active(s, *held.hyst); };
  const double x_lim = opt.divergence_factor * sc.actuator.stroke;
  const double v_lim = 1e3 * std::max(std::fabs(sc.actuator.v_max), std::fabs(sc.actuator.v_min));
  const double u_lim = 1e6 * std::max(sc.chain.x_max, sc.actuator.stroke);

  auto record = [&](double t, const State& s) -> bool {  // true: the current is at a limit
    auto& tr = res.trace;
    namespace pl = piezo::plant;
    const auto& d = plant.description();
    const InputVector u = plant.input(t, held);
    bool limited = false;
    const double I_amp = held.isolated ? 0.0 : plant.current(s, u, 0.0, &limited, held.sink_cap, held.hyst);
    const double I_br = held.g_branch * s[kVc];
    const double va = d.output(pl::kOutVamp, s, u);
    if (limited) ++res.stats.current_limited;
    if (lean) {  // metrics-only: the columns metrics::evaluate reads, from keep_from on
      if (t < keep_from - eps_keep) return limited;
      const double travel = d.output(pl::kOutTravel, s, u);
      tr.t.push_back(t);
      tr.x_travel.push_back(travel);
      tr.v_amp.push_back(va);
      tr.vc.push_back(s[kVc]);
      tr.i.push_back(I_amp - I_br);
      tr.i_amp.push_back(I_amp);
      tr.i_branch.push_back(I_br);
      if (lean->watch && lean->watch->feed(t, travel)) watch_missed = true;
      return limited;
    }
    tr.t.push_back(t);
    tr.x_ref.push_back(loop.x_ref());
    tr.x.push_back(s[kPos]);
    tr.x_travel.push_back(d.output(pl::kOutTravel, s, u));
    tr.v.push_back(s[kVel]);
    tr.x_sensed.push_back(loop.x_sensed());
    tr.v_sensor.push_back(d.output(pl::kOutVsensor, s, u));
    tr.v_adc.push_back(loop.v_adc());
    tr.u.push_back(loop.u());
    tr.v_dac.push_back(loop.v_dac());
    tr.v_amp.push_back(va);
    tr.vc.push_back(s[kVc]);
    tr.i.push_back(I_amp - I_br);
    tr.p.push_back(va * I_amp);
    tr.f_ext.push_back(u[pl::kInForce]);
    tr.i_amp.push_back(I_amp);
    tr.i_branch.push_back(I_br);
    return limited;
  };
  auto diverged = [&](double t, const State& s) -> bool {
    std::string why;
    if (!s.allFinite()) why = "the state is not finite";
    else if (std::fabs(s[kPos]) > x_lim)
      why = fmt::format("|x| = {} exceeds {:g} x stroke", units::format(std::fabs(s[kPos]), "m"),
                        opt.divergence_factor);
    else if (std::fabs(s[kVc]) > v_lim) why = fmt::format("|Vc| = {}", units::format(std::fabs(s[kVc]), "V"));
    else if (std::fabs(loop.controller().raw_output()) > u_lim) why = "the controller output grows without bound";
    if (why.empty()) return false;
    res.status = Status::diverged;
    res.message = fmt::format("diverged at t = {}: {}", units::format(t, "s"), why);
    return true;
  };

  // Switch events (ch. 7.3.2): each discharge branch closes at RELEASE + its delay; a dc_supply
  // driver's isolation switch opens at RELEASE. Scheduled once the release is known.
  struct SwitchEvent {
    double t;
    double g;       // conductance added [S]
    bool isolate;   // opens the driver's isolation switch
  };
  std::vector<SwitchEvent> sw;
  std::size_t isw = 0;
  bool sw_scheduled = sc.chain.branches.empty() && sc.chain.driver == chain::DriverKind::amplifier;

  // Switches due at t act from t on (rows at t show the state after them, right-continuous).
  const double eps_sw = 1e-9 * std::min(opt.output_dt, sc.controller.sample_time());
  auto apply_switches = [&](double t) {
    while (isw < sw.size() && sw[isw].t <= t + eps_sw) {
      held.g_branch += sw[isw].g;
      held.isolated = held.isolated || sw[isw].isolate;
      ++isw;
    }
  };

  double t_neg = NAN;  // since when the amplifier sinks (chopping)
  long k_out = 0;  // next output index
  const double eps_t = 1e-9 * std::min(dt, Ts);
  double pending = 0.0, t_pending = HUGE_VAL;  // DAC update waiting for t_n + tau
  Held last{NAN, 0.0, 0.0, NAN};               // held input of the last integrator reset
  for (long n = 0;; ++n) {
    const double t_n = static_cast<double>(n) * Ts;
    if (t_n > t_end + eps_t) break;
    if (t_pending <= t_n + eps_t) {  // tau = Ts: the update of sample n-1 lands on t_n
      held.v = pending;
      t_pending = HUGE_VAL;
    }
    const double target = loop.sample(t_n, y, held, res.stats);
    if (tau > 0.0) {
      pending = target;
      t_pending = t_n + tau;
    } else {
      held.v = target;
    }
    if (!sw_scheduled && loop.generator().release_time() >= 0.0) {
      const double t_rel = loop.generator().release_time();
      for (const auto& b : sc.chain.branches) sw.push_back({t_rel + b.delay, 1.0 / b.resistance, false});
      if (sc.chain.driver == chain::DriverKind::dc_supply) sw.push_back({t_rel, 0.0, true});
      std::stable_sort(sw.begin(), sw.end(), [](const SwitchEvent& a, const SwitchEvent& b) { return a.t < b.t; });
      sw_scheduled = true;
    }
    apply_switches(t_n);
    if (sc.chain.amp.chop_slew > 0.0 && !held.isolated) {  // ch. 7.3.1 chopping, checked once per sample
      // Linearised slew as in Fig. 7.4: |I| over the time since the current turned negative.
      const double I = plant.current(t_n, y, held);
      const auto& a = sc.chain.amp;
      if (I >= 0.0) {
        held.sink_cap = HUGE_VAL;
        t_neg = NAN;
      } else {
        if (std::isnan(t_neg)) t_neg = t_n;
        const double onset = a.chop_onset * (a.i_sink_max > 0.0 ? a.i_sink_max : HUGE_VAL);
        if (!std::isfinite(held.sink_cap) && t_n > t_neg && -I >= onset && -I / (t_n - t_neg) > a.chop_slew) {
          held.sink_cap = a.chop_fraction * -I;
          ++res.stats.chops;
        }
      }
    }
    // The output row at a sample instant shows the values after the sample (right-continuous).
    if (std::fabs(static_cast<double>(k_out) * dt - t_n) <= eps_t) {
      record(t_n, y);
      ++k_out;
    }
    res.t_end_reached = t_n;
    if (diverged(t_n, y)) break;
    const double t_next = std::min(static_cast<double>(n + 1) * Ts, t_end);
    if (t_next <= t_n + eps_t) break;

    // Integrate [t_n, t_next] in segments split at force breakpoints and at the DAC update;
    // never past an event. A segment start is a discontinuity only if the plant's input jumps.
    double t_seg = t_n;
    bool failed = false, at_break = false;
    while (t_seg < t_next - eps_t && !failed) {
      if (t_pending <= t_seg + eps_t) {
        held.v = pending;
        t_pending = HUGE_VAL;
      }
      apply_switches(t_seg);
      const bool switched =
          held.g_branch != last.g_branch || held.isolated != last.isolated || held.sink_cap != last.sink_cap;
      const Jump jump = at_break || switched || held.base_t0 != last.base_t0 || std::isnan(last.v) ? Jump::other
                        : held.v != last.v                                            ? Jump::target
                                                                                      : Jump::none;
      last = held;
      while (ib < breaks.size() && breaks[ib] <= t_seg + eps_t) ++ib;
      double t_stop = t_next;
      at_break = false;
      if (ib < breaks.size() && breaks[ib] < t_stop - eps_t) {
        t_stop = breaks[ib];
        at_break = true;
      }
      if (t_pending < t_stop - eps_t) {
        t_stop = t_pending;
        at_break = false;
      }
      if (isw < sw.size() && sw[isw].t < t_stop - eps_t) {
        t_stop = sw[isw].t;
        at_break = false;
      }
      // One segment [t_seg, t_stop]: outputs on the grid, then the stop. Returns the first time
      // at which the exact path finds a current limit active (then nothing of it is recorded
      // beyond that row), or a negative value.
      auto segment = [&](Integrator& in, Jump j, bool check) -> double {
        in.reset(t_seg, y, held, t_stop, j);
        if (check && (plant.current_limited(t_seg, y, held) || held.g_branch > 0.0 || held.isolated || h_active(y)))
          return t_seg;
        if (rows && &in == exact.get()) {  // metrics-only rows by projection
          const InputVector u0 = plant.input(t_seg, held);
          for (;;) {
            const double t_o = static_cast<double>(k_out) * dt;
            if (t_o >= t_stop - eps_t || t_o > t_end + eps_t) break;
            const bool keep = t_o >= keep_from - eps_keep;
            if (!keep && check) {  // only the limit check: the current alone
              const double I = rows->current_at(t_o - t_seg, y, u0);
              const bool limited = I > i_hi || I < i_lo;
              if (limited) ++res.stats.current_limited;
              ++k_out;
              if (limited) return t_o;
            } else if (keep) {
              const RowProjector::Out o = rows->at(t_o - t_seg, y, u0);
              const bool limited = o[1] > i_hi || o[1] < i_lo;
              if (limited) ++res.stats.current_limited;
              // No branches where the projector runs: i_amp = i and the branch columns (vc,
              // i_branch) are not read by the metrics, so four columns suffice.
              auto& tr = res.trace;
              tr.t.push_back(t_o);
              tr.x_travel.push_back(o[0]);
              tr.v_amp.push_back(o[2]);
              tr.i.push_back(o[1]);
              if (lean->watch && lean->watch->feed(t_o, o[0])) watch_missed = true;
              ++k_out;
              if (check && limited) return t_o;
            } else {
              ++k_out;
            }
          }
          in.advance(t_stop, y);
          if (check && plant.current_limited(t_stop, y, held)) return t_stop;
          return -1.0;
        }
        for (;;) {
          const double t_o = static_cast<double>(k_out) * dt;
          if (t_o >= t_stop - eps_t || t_o > t_end + eps_t) break;
          in.advance(t_o, y);
          const bool limited = record(t_o, y);  // the caller drops the row if it hands over
          ++k_out;
          if (check && (limited || h_active(y))) return t_o;
        }
        in.advance(t_stop, y);
        if (check && (plant.current_limited(t_stop, y, held) || h_active(y))) return t_stop;
        return -1.0;
      };
      try {
        if (!on_cvode) {
          const State y0 = y;
          const long k0 = k_out, limited0 = res.stats.current_limited;
          const std::size_t rows0 = res.trace.size();
          const double t_hit = segment(*exact, jump, check_limits);
          ++res.stats.segments_exact;
          if (t_hit >= 0.0) {  // nothing of this interval is kept from the exact path
            k_out = k0;
            res.trace.truncate(rows0);
            res.stats.current_limited = limited0;
          }
          if (t_hit >= 0.0 && kind == IntegratorKind::exact) {
            res.status = Status::refused;
            res.message = fmt::format(
                "{} at t = {}; the exact path cannot follow it (simulation.integrator: cvode or auto)",
                held.g_branch > 0.0 ? "a discharge branch closes"
                : held.isolated     ? "the driver's isolation switch opens"
                : h_active(y)       ? "the hysteresis voltage H(q) becomes active"
                                    : "the amplifier current limit becomes active",
                units::format(t_hit, "s"));
            failed = true;
          } else if (t_hit >= 0.0) {  // auto: hand the whole interval over to CVODE
            y = y0;
            on_cvode = true;
            cvode_fresh = true;
            ++res.stats.handovers;
          }
        }
        if (on_cvode && !failed) {
          segment(*cvode, cvode_fresh ? Jump::other : jump, false);
          cvode_fresh = false;
          ++res.stats.segments_cvode;
          // auto: back to the exact path once an interval ends with the limits inactive.
          if (kind == IntegratorKind::auto_ && plant.mode_of(t_stop, y, held) == AmpMode::free && held.g_branch == 0.0 &&
              !held.isolated && !plant.has_hysteresis())
            on_cvode = false;
        }
      } catch (const std::runtime_error& e) {
        res.status = Status::diverged;
        res.message = fmt::format("stopped at t = {}: {}", units::format(t_seg, "s"), e.what());
        failed = true;
      }
      t_seg = t_stop;
    }
    if (failed) break;
    res.t_end_reached = t_next;
    if (watch_missed) {
      res.status = Status::stopped;
      res.message = fmt::format("stopped at t = {}: {} limit missed", units::format(t_next, "s"), lean->watch->which());
      break;
    }
    if (t_next >= t_end - eps_t && t_next < static_cast<double>(n + 1) * Ts - eps_t) {
      // t_end is not a sample instant: close the trace there.
      if (std::fabs(static_cast<double>(k_out) * dt - t_next) <= eps_t) record(t_next, y);
      break;
    }
  }

  res.moves = loop.generator().moves();
  // Only moves that started within the run are reported.
  std::erase_if(res.moves, [&](const reference::Move& m) {
    return m.t_start > res.t_end_reached || (lean && m.t_start < keep_from - eps_keep);
  });
  res.metrics = evaluate_moves(res.trace, res.moves, sc);
  for (const auto* in : {exact.get(), cvode.get()}) {
    if (!in) continue;
    const IntegratorStats s = in->stats();
    auto& t = res.stats.integrator;
    t.steps += s.steps, t.rhs_evals += s.rhs_evals, t.jac_evals += s.jac_evals;
    t.error_test_fails += s.error_test_fails, t.restarts += s.restarts, t.lin_setups += s.lin_setups;
    t.limit_corners += s.limit_corners;
    t.slip_changes += s.slip_changes;
  }
  if (res.stats.current_limited > 0)
    res.warnings.push_back(fmt::format("amplifier at its current limit for {} output rows", res.stats.current_limited));
  if (res.stats.amp_voltage_limited > 0)
    res.warnings.push_back(fmt::format("amplifier output clipped to its voltage range for {} samples",
                                       res.stats.amp_voltage_limited));
  if (res.stats.dac_clipped > 0)
    res.warnings.push_back(fmt::format("DAC command outside its range for {} samples", res.stats.dac_clipped));
  res.stats.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
}
}  // namespace

}  // namespace piezo::sim
