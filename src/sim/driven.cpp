// Driven runs: a sampled voltage waveform replayed through the plant (no digital loop).
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

#include "sim/simulator.hpp"
#include "units/quantity.hpp"

namespace piezo::sim {

namespace pl = piezo::plant;

namespace {

pl::InputAt input_at(const Drive& d) {
  return d.at == DriveAt::terminals ? pl::InputAt::terminals : pl::InputAt::amplifier_output;
}

/// Reads a drive at non-decreasing times in O(1) amortised: the Held of the segment at t
/// (V(s) = v + v_slope (s - t), right-continuous at the samples).
class Cursor {
 public:
  Cursor(const Drive& d, Held base) : d_(d), base_(base) { base_.drive = nullptr; }
  Held at(double t) {
    const std::size_t n = d_.t.size();
    while (i_ + 2 < n && d_.t[i_ + 1] <= t) ++i_;
    Held h = base_;
    h.t0 = t;
    if (t < d_.t.front() || t >= d_.t.back()) {
      h.v = t < d_.t.front() ? d_.v.front() : d_.v.back();
    } else if (d_.hold == DriveHold::zoh) {
      h.v = d_.v[i_];
    } else {
      h.v_slope = (d_.v[i_ + 1] - d_.v[i_]) / (d_.t[i_ + 1] - d_.t[i_]);
      h.v = d_.v[i_] + h.v_slope * (t - d_.t[i_]);
    }
    return h;
  }

 private:
  const Drive& d_;
  Held base_;
  std::size_t i_ = 0;
};

/// The drive's event loop: calls out(k, t_out[k], y, h) at every requested time, h giving V(t)
/// and dV/dt exactly at t. Returns "" or why it stopped.
template <class Out>
std::string drive_loop(const Scenario& sc, const Plant& plant, Integrator& integ, bool exact, const Drive& drive,
                       std::span<const double> t_out, Out&& out) {
  const std::size_t n_out = t_out.size();
  if (n_out == 0) return {};
  const double t0 = std::min(drive.t.front(), t_out.front());
  const double t_last = t_out.back();
  const double span = std::max(t_last - t0, drive.t.back() - drive.t.front());
  const double eps_t = 1e-12 * span;
  std::vector<double> breaks = sc.disturbance.force ? sc.disturbance.force->breakpoints() : std::vector<double>{};
  std::sort(breaks.begin(), breaks.end());
  Held hout;  // CVODE on an interpolated drive reads the drive itself
  hout.drive = &drive;
  if (sc.disturbance.base && !sc.disturbance.base->start_at_release) hout.base_t0 = sc.disturbance.base->start;
  // H(q): at rest at the drive's first value from the history's state; CVODE follows the modes.
  HystState hs0;
  State y = plant.equilibrium(drive.v.front(), plant.force(t0), &hs0);
  if (plant.has_hysteresis()) {
    integ.set_hysteresis(hs0);
    hout.hyst = integ.hysteresis();
  }
  Cursor cur(drive, hout);
  // A segment boundary is needed at every drive sample for the exact path (new slope) and for a
  // held drive (the input jumps); CVODE on an interpolated drive reads V(t) continuously.
  const bool split = exact || drive.hold == DriveHold::zoh;
  std::size_t k = 0, ib = 0;
  std::size_t j = static_cast<std::size_t>(std::upper_bound(drive.t.begin(), drive.t.end(), t0 + eps_t) - drive.t.begin());
  double t = t0;
  bool first = true, at_break = false;
  while (k < n_out) {
    while (k < n_out && t_out[k] <= t + eps_t) {  // outputs at the current time
      out(k, t_out[k], y, cur.at(t_out[k]));
      ++k;
    }
    if (k >= n_out) break;
    while (j < drive.t.size() && drive.t[j] <= t + eps_t) ++j;
    while (ib < breaks.size() && breaks[ib] <= t + eps_t) ++ib;
    double t_stop = t_last;
    if (split && j < drive.t.size() && drive.t[j] < t_stop) t_stop = drive.t[j];
    const bool next_is_break = ib < breaks.size() && breaks[ib] < t_stop;
    if (next_is_break) t_stop = breaks[ib];
    const Held h = split ? cur.at(t) : hout;  // split: one segment, V(s) = v + v_slope (s - t)
    // Restart where the input may jump: the start, every held sample, every force breakpoint.
    integ.reset(t, y, h, t_stop, first || split || at_break ? Jump::other : Jump::none);
    first = false;
    at_break = next_is_break;
    try {
      while (k < n_out && t_out[k] < t_stop - eps_t) {
        integ.advance(t_out[k], y);
        if (!y.allFinite()) return fmt::format("the state is not finite at t = {}", units::format(t_out[k], "s"));
        out(k, t_out[k], y, cur.at(t_out[k]));
        ++k;
      }
      integ.advance(t_stop, y);
    } catch (const std::runtime_error& e) {
      return fmt::format("stopped at t = {}: {}", units::format(t, "s"), e.what());
    }
    if (!y.allFinite()) return fmt::format("the state is not finite at t = {}", units::format(t_stop, "s"));
    t = t_stop;
  }
  return {};
}

std::unique_ptr<Integrator> make_integrator(const Plant& plant, const Scenario& sc, const SimOptions& opt) {
  // A drive imposes the voltage (no current limit): auto is the exact path, or CVODE where the
  // hysteresis voltage H(q) is active (a drive moves the charge from its start: the whole run).
  if (plant.has_hysteresis()) {
    if (opt.integrator == IntegratorKind::exact)
      throw std::invalid_argument(
          "simulation.integrator: the exact path cannot follow the hysteresis voltage H(q) (actuator.hysteresis); use "
          "'cvode' or 'auto'");
    if (opt.integrator == IntegratorKind::auto_) return make_cvode(plant, opt);
  }
  // The two-slope spring: the exact path is the linear description alone (one k); a drive is
  // not checked row by row, so auto runs CVODE with the side change x = 0 as a root function.
  if (plant.has_asymmetry()) {
    if (opt.integrator == IntegratorKind::exact)
      throw std::invalid_argument(
          "simulation.integrator: the exact path cannot follow the two-slope spring (actuator.k_compression); use "
          "'cvode' or 'auto'");
    if (opt.integrator == IntegratorKind::auto_) return make_cvode(plant, opt);
  }
  switch (opt.integrator) {
    case IntegratorKind::exact:
    case IntegratorKind::auto_: return make_exact(plant, sc);
    case IntegratorKind::rk4: return make_fixed_rk4(plant, opt.max_step);
    case IntegratorKind::cvode: break;
  }
  return make_cvode(plant, opt);
}

// What a driven run integrates with: the exact path, or CVODE for auto where H(q) is active.
std::string used_integrator(const SimOptions& opt, bool exact) {
  return exact ? "exact" : opt.integrator == IntegratorKind::auto_ ? "cvode" : integrator_name(opt.integrator);
}

void check_times(std::span<const double> t_out) {
  for (std::size_t i = 0; i < t_out.size(); ++i) {
    if (!std::isfinite(t_out[i])) throw std::invalid_argument(fmt::format("driven run: t_out[{}] is not finite", i));
    if (i > 0 && t_out[i] < t_out[i - 1])
      throw std::invalid_argument(fmt::format("driven run: t_out[{}] = {:g} s is before t_out[{}]", i, t_out[i], i - 1));
  }
}

}  // namespace

void run_driven(const Scenario& sc, const Drive& drive, std::span<const double> t_out, const SimOptions& opt,
                DrivenRun& res) {
  opt.validate();
  drive.validate();
  check_times(t_out);
  const Plant plant(sc, input_at(drive));
  auto integ = make_integrator(plant, sc, opt);
  const std::size_t n = t_out.size();
  res.status = Status::ok;
  res.message.clear();
  res.current_over_limit = 0;
  res.t.assign(t_out.begin(), t_out.end());
  res.x.resize(n);
  res.x_sensed.resize(n);
  res.current.resize(n);
  res.vc.resize(n);
  const double i_hi = sc.chain.amp.i_source_max > 0.0 ? sc.chain.amp.i_source_max : HUGE_VAL;
  const double i_lo = sc.chain.amp.i_sink_max > 0.0 ? -sc.chain.amp.i_sink_max : -HUGE_VAL;
  const auto& d = plant.description();
  const bool exact = !plant.has_hysteresis() && !plant.has_asymmetry() &&
                     (opt.integrator == IntegratorKind::exact || opt.integrator == IntegratorKind::auto_);
  res.integrator = {integrator_name(opt.integrator), used_integrator(opt, exact)};
  const std::string why = drive_loop(sc, plant, *integ, exact, drive, t_out,
                                     [&](std::size_t k, double t, const State& y, const Held& h) {
                                       const InputVector u = plant.input(t, h);
                                       res.x[k] = y[kPos];
                                       res.x_sensed[k] = d.output(pl::kOutXsensed, y, u);
                                       res.vc[k] = d.output(pl::kOutVc, y, u);
                                       const double I = plant.current(t, y, h);
                                       res.current[k] = I;
                                       if (I > i_hi || I < i_lo) ++res.current_over_limit;
                                     });
  if (!why.empty()) {
    res.status = Status::diverged;
    res.message = why;
  }
  res.stats = integ->stats();
}

DrivenRun run_driven(const Scenario& sc, const Drive& drive, std::span<const double> t_out, const SimOptions& opt) {
  DrivenRun r;
  run_driven(sc, drive, t_out, opt, r);
  return r;
}

std::vector<reference::Move> drive_moves(const Drive& d, double x_per_volt, double x_offset) {
  // Plateaus: maximal runs within 0.5 % of the drive's range of their first value, lasting at
  // least 2 % of the drive (the first and the last run always count: the run starts at rest and
  // ends where the drive leaves it). A move joins two consecutive plateaus at different levels.
  struct Plateau {
    double t0, t1, level;
  };
  double lo = d.v.front(), hi = d.v.front();
  for (double v : d.v) lo = std::min(lo, v), hi = std::max(hi, v);
  const double tol = 0.005 * (hi - lo);
  const double min_len = 0.02 * (d.t.back() - d.t.front());
  std::vector<Plateau> ps;
  for (std::size_t i = 0; i < d.v.size();) {
    std::size_t j = i;
    double sum = 0.0;
    while (j < d.v.size() && std::fabs(d.v[j] - d.v[i]) <= tol) sum += d.v[j++];
    const bool edge = i == 0 || j == d.v.size();
    if (edge || d.t[j - 1] - d.t[i] >= min_len) ps.push_back({d.t[i], d.t[j - 1], sum / static_cast<double>(j - i)});
    i = j;
  }
  std::vector<reference::Move> moves;
  if (!(hi > lo)) return moves;
  for (std::size_t k = 0; k + 1 < ps.size(); ++k) {
    if (std::fabs(ps[k + 1].level - ps[k].level) <= tol) continue;
    moves.push_back({ps[k].t1, x_per_volt * ps[k].level + x_offset, x_per_volt * ps[k + 1].level + x_offset, ps[k + 1].t0});
  }
  return moves;
}

namespace detail {

void simulate_drive(const Scenario& sc, const SimOptions& opt, SimResult& res) {
  const Drive& drive = *sc.drive;
  drive.validate();
  const Plant plant(sc, input_at(drive));
  auto integ = make_integrator(plant, sc, opt);
  const double dt = opt.output_dt, t_end = opt.t_end;
  const auto n_out = static_cast<std::size_t>(std::floor(t_end / dt * (1 + 1e-12))) + 1;
  std::vector<double> t_out(n_out);
  for (std::size_t k = 0; k < n_out; ++k) t_out[k] = static_cast<double>(k) * dt;
  auto& tr = res.trace;
  tr.reserve(n_out);
  const double x_per_v = sc.actuator.dc_gain();
  const double i_hi = sc.chain.amp.i_source_max > 0.0 ? sc.chain.amp.i_source_max : HUGE_VAL;
  const double i_lo = sc.chain.amp.i_sink_max > 0.0 ? -sc.chain.amp.i_sink_max : -HUGE_VAL;
  const auto& d = plant.description();
  long over = 0;
  const bool exact = !plant.has_hysteresis() && !plant.has_asymmetry() &&
                     (opt.integrator == IntegratorKind::exact || opt.integrator == IntegratorKind::auto_);
  res.integrator.used = used_integrator(opt, exact);
  const std::string why = drive_loop(sc, plant, *integ, exact, drive, t_out,
                                     [&](std::size_t, double t, const State& y, const Held& h) {
                                       const pl::InputVector u = plant.input(t, h);
                                       const pl::OutputVector o = d.outputs(y, u);
                                       const double I = plant.current(t, y, h);
                                       tr.t.push_back(t);
                                       tr.x_ref.push_back(x_per_v * u[pl::kInV]);
                                       tr.x.push_back(o[pl::kOutX]);
                                       tr.x_travel.push_back(o[pl::kOutTravel]);
                                       tr.v.push_back(o[pl::kOutVel]);
                                       tr.x_sensed.push_back(o[pl::kOutXsensed]);
                                       tr.v_sensor.push_back(o[pl::kOutVsensor]);
                                       tr.v_adc.push_back(o[pl::kOutVadc]);
                                       tr.u.push_back(0.0);
                                       tr.v_dac.push_back(0.0);
                                       tr.v_amp.push_back(o[pl::kOutVamp]);
                                       tr.vc.push_back(o[pl::kOutVc]);
                                       tr.i.push_back(I);
                                       tr.p.push_back(o[pl::kOutVamp] * I);
                                       tr.f_ext.push_back(u[pl::kInForce]);
                                       tr.i_amp.push_back(I);
                                       tr.i_branch.push_back(0.0);
                                       if (I > i_hi || I < i_lo) ++over;
                                     });
  if (!why.empty()) {
    res.status = Status::diverged;
    res.message = why;
  }
  res.t_end_reached = tr.t.empty() ? 0.0 : tr.t.back();
  res.stats.integrator = integ->stats();
  res.moves = drive_moves(drive, sc.actuator.dc_gain(), plant.force(t_out.front()) / sc.actuator.k);
  if (sc.actuator.asymmetric()) {
    // A level below x = 0 rests on the compression side: (T V + F) / k_compression (eq. 5.2 at rest).
    const double to_compression = sc.actuator.k / sc.actuator.k_compression;
    for (auto& m : res.moves) {
      if (m.x_start < 0.0) m.x_start *= to_compression;
      if (m.x_end < 0.0) m.x_end *= to_compression;
    }
  }
  std::erase_if(res.moves, [&](const reference::Move& m) { return m.t_start > res.t_end_reached; });
  res.metrics = evaluate_moves(res.trace, res.moves, sc);
  if (over > 0)
    res.warnings.push_back(
        fmt::format("the current exceeds the amplifier's limits at {} output rows (a driven voltage is not clipped)", over));
  if (sc.disturbance.base && sc.disturbance.base->start_at_release)
    res.warnings.push_back("a drive has no release: the base vibration set to start at release is not applied");
}

}  // namespace detail

}  // namespace piezo::sim
