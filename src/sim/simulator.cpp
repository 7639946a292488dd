#include "sim/simulator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>

#include <fmt/format.h>

#include "units/quantity.hpp"

namespace piezo {
namespace {
std::string bytes_text(double b) {
  return b < 1024.0 * 1024 * 1024 ? fmt::format("{:.3g} MiB", b / (1024.0 * 1024)) : fmt::format("{:.3g} GiB", b / (1024.0 * 1024 * 1024));
}
}  // namespace

void SimOptions::validate(double sample_time) const {
  if (!(t_end > 0.0 && std::isfinite(t_end))) throw std::invalid_argument("simulation.t_end: expected > 0");
  if (!(output_dt > 0.0 && std::isfinite(output_dt))) throw std::invalid_argument("simulation.output_dt: expected > 0");
  if (!(rtol > 0.0) || !(atol > 0.0)) throw std::invalid_argument("simulation.rtol/atol: expected > 0");
  if (max_steps < 1) throw std::invalid_argument("simulation.max_steps: expected >= 1");
  // Work estimate: the trace is held in memory (rows x columns doubles) before it is written.
  const double rows = std::floor(t_end / output_dt) + 1;
  const double cols = static_cast<double>(sim::Trace::names().size());
  const double bytes = rows * cols * 8.0;
  if (bytes > kMaxTraceBytes)
    throw std::invalid_argument(fmt::format(
        "simulation.output_dt: {} over {} is {:.3g} rows x {} columns x 8 bytes = {} of trace (limit {}); "
        "raise output_dt or shorten t_end",
        units::format(output_dt, "s"), units::format(t_end, "s"), rows, cols, bytes_text(bytes), bytes_text(kMaxTraceBytes)));
  if (sample_time > 0.0 && t_end / sample_time > kMaxSamples)
    throw std::invalid_argument(fmt::format(
        "simulation.t_end: {} at a {} sample time is {:.3g} controller samples (limit {:.3g}); shorten t_end or "
        "lower controller.sample_rate",
        units::format(t_end, "s"), units::format(sample_time, "s"), t_end / sample_time, kMaxSamples));
}

}  // namespace piezo

namespace piezo::sim {
namespace {

/// The digital side of the loop: what the MCU does at every ADC interrupt (Fig. 5.6).
class DigitalLoop {
 public:
  DigitalLoop(const Scenario& sc, const Plant& plant)
      : sc_(sc),
        plant_(plant),
        ctrl_(sc.controller),
        gen_(sc.reference, sc.triggers, sc.controller.sample_time()),
        rng_(sc.chain.sensor.seed) {}

  /// Executes sample n at t: ADC, reference, controller, DAC. Updates the held input.
  void sample(double t, State& y, Held& h, SimStats& st) {
    x_ref_ = gen_.sample(t);
    if (sc_.disturbance.base && h.base_t0 < 0.0) {
      const auto& b = *sc_.disturbance.base;
      if (b.start_at_release) {
        if (gen_.release_time() >= 0.0) h.base_t0 = gen_.release_time();
      } else if (t >= b.start) {
        h.base_t0 = b.start;
      }
    }
    double v_in = plant_.adc_input(t, y, h);
    if (sc_.chain.sensor.enabled && sc_.chain.sensor.noise_rms > 0.0) {
      const double r = sc_.chain.divider.enabled ? sc_.chain.divider.ratio : 1.0;
      v_in += r * sc_.chain.sensor.noise_rms * noise_(rng_);
    }
    v_adc_ = sc_.chain.adc.convert(v_in);
    x_sensed_ = sc_.chain.position_from_adc(v_adc_);
    if (gen_.controller_active()) {
      const double e = ctrl_.structure() == control::Structure::feedforward ? x_ref_ : x_ref_ - x_sensed_;
      u_ = ctrl_.step(e);
    }
    const double cmd = sc_.chain.dac_command(u_);
    const auto& dac = sc_.chain.dac;
    if (dac.conv.bits > 0 && (cmd < dac.conv.v_min || cmd > dac.conv.v_max)) ++st.dac_clipped;
    v_dac_ = dac.conv.convert(cmd);
    if (v_dac_ < dac.linear_min || v_dac_ > dac.linear_max) ++st.dac_nonlinear;
    const double vin_amp = sc_.chain.amp_input(v_dac_);
    h.v_target = sc_.chain.amp_target(vin_amp);
    if (h.v_target != sc_.chain.amp.gain * vin_amp) ++st.amp_voltage_limited;
    plant_.settle_ideal_states(y, h);
    ++st.samples;
  }

  double x_ref() const { return x_ref_; }
  double x_sensed() const { return x_sensed_; }
  double v_adc() const { return v_adc_; }
  double u() const { return u_; }
  double v_dac() const { return v_dac_; }
  const control::Controller& controller() const { return ctrl_; }
  const reference::Generator& generator() const { return gen_; }

 private:
  const Scenario& sc_;
  const Plant& plant_;
  control::Controller ctrl_;
  reference::Generator gen_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  double x_ref_ = 0.0, x_sensed_ = 0.0, v_adc_ = 0.0, u_ = 0.0, v_dac_ = 0.0;
};

}  // namespace

std::vector<metrics::MoveMetrics> evaluate_moves(const Trace& tr, const std::vector<reference::Move>& moves,
                                                 const Scenario& sc) {
  std::vector<metrics::MoveMetrics> out;
  metrics::CurveView c{tr.t.data(), tr.x_travel.data(), tr.i.data(), tr.v_amp.data(), tr.size(), sc.actuator.R};
  for (size_t k = 0; k < moves.size(); ++k) {
    const auto& m = moves[k];
    const double t_end = k + 1 < moves.size() ? moves[k + 1].t_start : (tr.t.empty() ? m.t_start : tr.t.back());
    out.push_back(metrics::evaluate(c, m.t_start, t_end, m.x_start, m.x_end, sc.metrics, sc.hcb));
  }
  return out;
}

SimResult simulate(const Scenario& sc) {
  SimResult r;
  simulate(sc, r);
  return r;
}

void simulate(const Scenario& sc, SimResult& res) {
  const auto wall0 = std::chrono::steady_clock::now();
  sc.sim.validate(sc.controller.sample_time());
  res.status = Status::ok;
  res.message.clear();
  res.warnings.clear();
  res.stats = {};
  res.t_end_reached = 0.0;
  res.trace.clear();
  const Plant plant(sc);
  auto integ = sc.sim.integrator == IntegratorKind::exact ? make_exact(plant, sc) : make_cvode(plant, sc.sim);
  DigitalLoop loop(sc, plant);

  const double Ts = sc.controller.sample_time();
  const double dt = sc.sim.output_dt;
  const double t_end = sc.sim.t_end;
  const auto n_out = static_cast<long>(std::floor(t_end / dt * (1 + 1e-12))) + 1;
  res.trace.reserve(static_cast<size_t>(n_out));

  // Force breakpoints are extra events (the integrator restarts there too).
  std::vector<double> breaks = sc.disturbance.force ? sc.disturbance.force->breakpoints() : std::vector<double>{};
  std::sort(breaks.begin(), breaks.end());
  size_t ib = 0;

  State y = plant.initial_state();
  Held held;
  const double x_lim = sc.sim.divergence_factor * sc.actuator.stroke;
  const double v_lim = 1e3 * std::max(std::fabs(sc.actuator.v_max), std::fabs(sc.actuator.v_min));
  const double u_lim = 1e6 * std::max(sc.chain.x_max, sc.actuator.stroke);

  auto record = [&](double t, const State& s) {
    auto& tr = res.trace;
    const double I = plant.current(s);
    const double xm = plant.measured_position(t, s, held);
    tr.t.push_back(t);
    tr.x_ref.push_back(loop.x_ref());
    tr.x.push_back(s[kPos]);
    tr.x_travel.push_back(xm);
    tr.v.push_back(s[kVel]);
    tr.x_sensed.push_back(loop.x_sensed());
    tr.v_sensor.push_back(plant.sensor_output(t, s, held));
    tr.v_adc.push_back(loop.v_adc());
    tr.u.push_back(loop.u());
    tr.v_dac.push_back(loop.v_dac());
    tr.v_amp.push_back(s[kVamp]);
    tr.vc.push_back(s[kVc]);
    tr.i.push_back(I);
    tr.p.push_back(s[kVamp] * I);
    tr.f_ext.push_back(sc.disturbance.force ? sc.disturbance.force->at(t) : 0.0);
    if (plant.current_limited(s)) ++res.stats.current_limited;
  };
  auto diverged = [&](double t, const State& s) -> bool {
    std::string why;
    if (!s.allFinite()) why = "the state is not finite";
    else if (std::fabs(s[kPos]) > x_lim)
      why = fmt::format("|x| = {} exceeds {:g} x stroke", units::format(std::fabs(s[kPos]), "m"),
                        sc.sim.divergence_factor);
    else if (std::fabs(s[kVc]) > v_lim) why = fmt::format("|Vc| = {}", units::format(std::fabs(s[kVc]), "V"));
    else if (std::fabs(loop.controller().raw_output()) > u_lim) why = "the controller output grows without bound";
    if (why.empty()) return false;
    res.status = Status::diverged;
    res.message = fmt::format("diverged at t = {}: {}", units::format(t, "s"), why);
    return true;
  };

  long k_out = 0;  // next output index
  const double eps_t = 1e-9 * std::min(dt, Ts);
  Held prev_held{NAN, NAN};
  for (long n = 0;; ++n) {
    const double t_n = static_cast<double>(n) * Ts;
    if (t_n > t_end + eps_t) break;
    loop.sample(t_n, y, held, res.stats);
    // A sample is a discontinuity only if it changed what the plant sees.
    bool restart = held.v_target != prev_held.v_target || held.base_t0 != prev_held.base_t0;
    prev_held = held;
    // The output row at a sample instant shows the values after the sample (right-continuous).
    if (std::fabs(static_cast<double>(k_out) * dt - t_n) <= eps_t) {
      record(t_n, y);
      ++k_out;
    }
    res.t_end_reached = t_n;
    if (diverged(t_n, y)) break;
    const double t_next = std::min(static_cast<double>(n + 1) * Ts, t_end);
    if (t_next <= t_n + eps_t) break;

    // Integrate [t_n, t_next] in segments split at force breakpoints; never past an event.
    double t_seg = t_n;
    bool failed = false;
    while (t_seg < t_next - eps_t && !failed) {
      while (ib < breaks.size() && breaks[ib] <= t_seg + eps_t) ++ib;
      const double t_stop = (ib < breaks.size() && breaks[ib] < t_next - eps_t) ? breaks[ib] : t_next;
      integ->reset(t_seg, y, held, t_stop, restart);
      restart = true;  // the next segment starts at a force breakpoint
      try {
        for (;;) {
          const double t_o = static_cast<double>(k_out) * dt;
          if (t_o >= t_stop - eps_t || t_o > t_end + eps_t) break;
          integ->advance(t_o, y);
          record(t_o, y);
          ++k_out;
        }
        integ->advance(t_stop, y);
      } catch (const std::runtime_error& e) {
        res.status = Status::diverged;
        res.message = fmt::format("stopped at t = {}: {}", units::format(t_seg, "s"), e.what());
        failed = true;
      }
      t_seg = t_stop;
    }
    if (failed) break;
    res.t_end_reached = t_next;
    if (t_next >= t_end - eps_t && t_next < static_cast<double>(n + 1) * Ts - eps_t) {
      // t_end is not a sample instant: close the trace there.
      if (std::fabs(static_cast<double>(k_out) * dt - t_next) <= eps_t) record(t_next, y);
      break;
    }
  }

  res.moves = loop.generator().moves();
  // Only moves that started within the run are reported.
  std::erase_if(res.moves, [&](const reference::Move& m) { return m.t_start > res.t_end_reached; });
  res.metrics = evaluate_moves(res.trace, res.moves, sc);
  res.stats.integrator = integ->stats();
  if (res.stats.current_limited > 0) {
    if (sc.sim.integrator == IntegratorKind::exact)
      res.warnings.push_back("the amplifier current limit was exceeded; the exact path ignores it (use cvode)");
    else
      res.warnings.push_back(fmt::format("amplifier at its current limit for {} output rows", res.stats.current_limited));
  }
  if (res.stats.amp_voltage_limited > 0)
    res.warnings.push_back(fmt::format("amplifier output clipped to its voltage range for {} samples",
                                       res.stats.amp_voltage_limited));
  if (res.stats.dac_clipped > 0)
    res.warnings.push_back(fmt::format("DAC command outside its range for {} samples", res.stats.dac_clipped));
  res.stats.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
}

}  // namespace piezo::sim
