#include "analysis/loop_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>


namespace piezo::analysis {

using namespace lti;

namespace {
[[noreturn]] void bad_option(const std::string& m) { throw std::invalid_argument("analysis." + m); }
}  // namespace

void LoopOptions::validate() const {
  if (!(prewarp_hz >= 0.0) || !std::isfinite(prewarp_hz)) bad_option("prewarp: expected a frequency >= 0 Hz");
  if (plant_delay_samples < 0 || plant_delay_samples > 100) bad_option("delay_samples: expected 0..100");
}

void ReportOptions::validate() const {
  auto bad = bad_option;
  if (!(f_min_hz > 0.0)) bad("f_min: expected a frequency > 0 Hz");
  if (!(f_max_hz >= 0.0) || (f_max_hz > 0.0 && f_max_hz <= f_min_hz)) bad("f_max: expected 0 (auto) or > f_min");
  if (bode_points != 0 && (bode_points < 2 || bode_points > 1000000)) bad("bode_points: expected 2..1000000");
  if (!(step_duration > 0.0) || step_duration > 100.0) bad("step_duration: expected 0 < t <= 100 s");
  if (root_locus && !(rl_gain_min > 0.0 && rl_gain_max > rl_gain_min)) bad("root_locus: expected 0 < gain_min < gain_max");
  if (root_locus && (rl_points < 2 || rl_points > 100000)) bad("root_locus.points: expected 2..100000");
  if (!(disk_skew >= -1.0 && disk_skew <= 1.0)) bad("disk_skew: expected -1 <= skew <= 1");
}

void AnalysisOptions::validate() const {
  loop.validate();
  report.validate();
}

std::vector<Root> describe_roots(const Rational& r, const Poly& p) {
  std::vector<Root> out;
  for (const Complex& x : r.domain == Domain::discrete ? poly_roots_z(p) : poly_roots(p)) out.push_back(describe_root(r, x));
  std::sort(out.begin(), out.end(), root_order);
  return out;
}

void add_linearisation_notes(const chain::SignalChain& c, std::vector<std::string>& notes) {
  // Chapter-7 hardware acts only after RELEASE; the linearisation is the loop before it.
  if (!c.branches.empty())
    notes.push_back(fmt::format("the {} discharge branch(es) are open in this linearisation (they close after RELEASE; "
                                "piezo-sim run simulates them)",
                                c.branches.size()));
  if (c.driver == chain::DriverKind::dc_supply)
    notes.push_back("the driver's isolation switch is closed in this linearisation (it opens at RELEASE)");
  if (c.amp.chop_slew > 0.0) notes.push_back("amplifier current chopping is not part of the linearisation");
}
namespace {
/// The margins' change with H(q) linearised (plant::hysteresis_linearisation): the same loop
/// evaluated with H = 0, and a note saying how H was linearised.
void hysteresis_effect(const Scenario& sc, const AnalysisOptions& opt, AnalysisResult& res) {
  HysteresisEffect& h = res.hysteresis;
  h.lin = plant::hysteresis_linearisation(sc);
  Scenario off = sc;
  off.actuator.hysteresis = model::Hysteresis::none;
  off.actuator.elements.clear();
  LoopEvaluator ev(off, opt.loop, opt.report);
  ev.evaluate(sc.controller);
  const Margins m = all_margins(to_rational(ev.loop()));  // as res.margins
  h.gm_off = m.gm;
  h.pm_off = m.pm;
  h.dm_off = m.dm;
  auto diff = [](double a, double b) { return std::isfinite(a) && std::isfinite(b) ? a - b : NAN; };
  h.dgm_db = diff(res.margins.gm.value, m.gm.value);
  h.dpm_deg = diff(res.margins.pm.value, m.pm.value);
  h.ddm_s = diff(res.margins.dm.value, m.dm.value);
  const auto& l = h.lin;
  const double elastance = 1.0 / sc.actuator.C;
  res.notes.push_back(fmt::format(
      "hysteresis: H(q) linearised about the operating point x = {:.4g} um (static V = {:.4g} V, H = {:.4g} V, the start "
      "of the reference's last move, {}) as the small-signal stiffness of the sticking MRC elements: {} of {} stick, "
      "K = {:.4g} V/C added to 1/C = {:.4g} V/C ({:+.2f} %); vs hysteresis off GM {:+.3g} dB, PM {:+.3g} deg, DM {:+.3g} us",
      l.x_op * 1e6, l.v_op, l.h_op,
      l.direction < 0 ? "falling: elements at +v_break stick" : l.direction > 0 ? "rising: elements at -v_break stick"
                                                                : "no move: only the elements inside their break-away stick",
      l.sticking, l.elements, l.k_stick, elastance, 100.0 * l.k_stick / elastance, h.dgm_db, h.dpm_deg, h.ddm_s * 1e6));
}
}  // namespace

AnalysisResult analyze(const Scenario& sc, const AnalysisOptions& opt) {
  opt.validate();
  AnalysisResult res;
  res.options = opt;
  // The summary quantities come from the evaluator; the rest are the extras of a full report.
  LoopEvaluator ev(sc, opt.loop, opt.report);
  res.settling_band = ev.settling_band();
  const control::Controller& ctl = sc.controller;
  const LoopSummary& s = ev.evaluate(ctl);
  res.plant_continuous = ev.plant_continuous();
  res.plant_bandwidth_hz = ev.plant_bandwidth_hz();
  res.plant_peak = ev.plant_peak();
  res.plant = ev.plant();
  res.controller = to_rational(ev.controller());
  res.loop = to_rational(ev.loop());
  res.closed = to_rational(ev.closed());
  res.sens = to_rational(ev.sensitivity());
  res.feedback = s.feedback;
  if (!res.feedback)
    res.notes.push_back(
        "open-loop controller: poles, stability and step are those of r -> y = C G; the margins are those C G "
        "would have under unity feedback (Table 4.1 convention)");
  if (sc.linear_plant)
    res.notes.push_back(fmt::format("plant: the scenario's linear plant ({}{}); the actuator and chain are not part of the loop",
                                    sc.linear_plant->type,
                                    sc.linear_plant->G.domain == Domain::discrete ? ", discrete" : ", continuous"));
  if (opt.loop.domain == Domain::continuous && !ctl.sections().empty())
    res.notes.push_back("continuous domain: C(s) is the inverse-Tustin equivalent of C(z)");

  res.margins = all_margins(res.loop);
  res.stable = s.stable;
  res.max_pole_radius = s.max_pole_radius;
  res.max_pole_real = s.max_pole_real;
  res.poles = describe_roots(res.closed, res.closed.den);
  double nearest = HUGE_VAL;  // the summary's dominant pole in the full list
  for (std::size_t i = 0; i < res.poles.size() && s.has_dominant; ++i)
    if (std::abs(res.poles[i].v - s.dominant.v) < nearest) {
      nearest = std::abs(res.poles[i].v - s.dominant.v);
      res.dominant = static_cast<int>(i);
    }
  res.zeros = describe_roots(res.closed, res.closed.num);
  res.plant_poles = describe_roots(res.plant, res.plant.den);
  res.plant_zeros = describe_roots(res.plant, res.plant.num);
  res.controller_poles = describe_roots(res.controller, res.controller.den);
  res.controller_zeros = describe_roots(res.controller, res.controller.num);
  if (res.stable) {
    res.bandwidth_hz = s.bandwidth_hz;
    res.closed_loop_peak = peak_gain(res.closed);
    res.sensitivity_peak = s.sensitivity_peak;
  }
  res.disk_margin = s.disk_margin;

  res.step.t.assign(ev.step_t().begin(), ev.step_t().end());
  res.step.y.assign(ev.step_y().begin(), ev.step_y().end());
  res.step.final_value = s.final_value;
  res.step.bounded = s.step_bounded;
  res.step.m = s.step;
  res.has_move = s.has_move;
  if (s.has_move) {
    res.move.t.assign(ev.move_t().begin(), ev.move_t().end());
    res.move.y.assign(ev.move_y().begin(), ev.move_y().end());
    res.move.final_value = s.final_value * ev.reference_move().x_end;
    res.move.bounded = s.move_bounded;
    res.move.m = s.move;
  }

  if (opt.report.bode_points > 0) {
    const double fmax = opt.report.f_max_hz > 0.0 ? opt.report.f_max_hz
                        : opt.loop.domain == Domain::discrete ? 0.999 * 0.5 / res.plant.Ts : 100e3;  // z = -1 excluded
    const double l0 = std::log10(opt.report.f_min_hz), l1 = std::log10(fmax);
    res.bode.resize(static_cast<std::size_t>(opt.report.bode_points));
    for (int i = 0; i < opt.report.bode_points; ++i) {
      BodeRow& b = res.bode[static_cast<std::size_t>(i)];
      b.f_hz = std::pow(10.0, l0 + (l1 - l0) * i / (opt.report.bode_points - 1));
      const double w = 2.0 * M_PI * b.f_hz;
      b.Gc = res.plant_continuous.at(w);
      b.G = res.plant.at(w);
      b.C = res.controller.at(w);
      b.L = b.C * b.G;
      b.T = res.closed.at(w);
      b.S = res.sens.at(w);
    }
  }
  if (opt.report.root_locus) {
    for (int i = 0; i < opt.report.rl_points; ++i) {
      RootLocusPoint pt;
      pt.gain = opt.report.rl_gain_min *
                std::pow(opt.report.rl_gain_max / opt.report.rl_gain_min, double(i) / (opt.report.rl_points - 1));
      const Poly ch = poly_axpby(1.0, res.loop.den, pt.gain, res.loop.num);
      if (opt.loop.domain == Domain::discrete) pt.poles = poly_roots_z(ch);
      else
        for (const Complex& r : poly_roots(ch)) pt.poles.push_back(r * res.loop.w0);
      res.root_locus.push_back(std::move(pt));
    }
  }
  if (opt.loop.domain == Domain::discrete && ctl.delay_samples() > 0)
    res.notes.push_back(fmt::format("C(z) includes the controller's {} sample(s) of computation delay", ctl.delay_samples()));
  if (!sc.linear_plant) add_linearisation_notes(sc.chain, res.notes);
  if (!sc.linear_plant && sc.actuator.hysteresis != model::Hysteresis::none) hysteresis_effect(sc, opt, res);
  if (!sc.linear_plant && sc.actuator.asymmetric()) {
    const plant::StiffnessLinearisation s = plant::stiffness_linearisation(sc);
    res.notes.push_back(fmt::format(
        "two-slope spring: linearised about the operating point x = {:.4g} um (the start of the reference's last move) "
        "on its {} side, k = {:.4g} N/um; the {} side's k = {:.4g} N/um (actuator.k_compression = {:.3g} k) acts only "
        "beyond x = 0 and is not part of this linearisation (piezo-sim run simulates it)",
        s.x_op * 1e6, s.compression ? "compression" : "elongation", s.k * 1e-6, s.compression ? "elongation" : "compression",
        (s.compression ? sc.actuator.k : sc.actuator.k_comp()) * 1e-6, sc.actuator.k_comp() / sc.actuator.k));
  }
  return res;
}

}  // namespace piezo::analysis
