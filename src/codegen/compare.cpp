#include "codegen/compare.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "units/quantity.hpp"

namespace piezo::codegen {

namespace {

/// Passes every call through and keeps the DAC command of each sample.
class Recorder final : public sim::SampleController {
 public:
  explicit Recorder(sim::SampleController& in) : in_(in) {}
  void reset() override {
    in_.reset();
    cmds.clear();
  }
  double step(double x_ref, double v_adc) override {
    const double c = in_.step(x_ref, v_adc);
    cmds.push_back(c);
    return c;
  }
  double u() const override { return in_.u(); }
  double raw_output() const override { return in_.raw_output(); }
  const char* implementation() const override { return in_.implementation(); }
  std::vector<double> cmds;

 private:
  sim::SampleController& in_;
};

double dac_code(const chain::Converter& d, double cmd) {
  if (d.bits <= 0) return cmd;
  const double lsb = (d.v_max - d.v_min) / (std::ldexp(1.0, d.bits) - 1.0);
  return std::round((std::clamp(cmd, d.v_min, d.v_max) - d.v_min) / lsb);
}

std::string metric_text(double v, const char* unit) {
  if (!std::isfinite(v)) return "-";
  return std::string(unit) == "%" ? fmt::format("{:.2f} %", v) : units::format(v, unit);
}

}  // namespace

double adc_code_x(const chain::SignalChain& ch) {
  if (ch.adc.bits <= 0) return 0.0;
  const double lsb = (ch.adc.v_max - ch.adc.v_min) / (std::ldexp(1.0, ch.adc.bits) - 1.0);
  const double r = ch.divider.enabled ? ch.divider.ratio : 1.0;
  const double g = ch.sensor.enabled ? ch.sensor.gain : 1.0;
  return std::fabs(lsb / (r * g));
}

std::string allowance_text(const Comparison& c) {
  if (c.adc_code_x == 0.0) return fmt::format("{} (tolerance {:g} of the stroke)", units::format(c.allowed_dx, "m"), c.tol);
  return fmt::format("{} (tolerance {:g} of the stroke + 2 ADC codes of {})", units::format(c.allowed_dx, "m"), c.tol,
                     units::format(c.adc_code_x, "m"));
}

double relative_difference(double a, double b) {
  if (std::isnan(a) && std::isnan(b)) return 0.0;
  if (a == b) return 0.0;
  return std::fabs(a - b) / std::fabs(a);
}

Comparison compare(const Scenario& sc, const sim::SimOptions& opt, sim::SampleController& c, double tol) {
  Comparison r;
  r.tol = tol;
  r.stroke = sc.actuator.stroke;
  r.adc_code_x = adc_code_x(sc.chain);
  r.allowed_dx = tol * r.stroke + 2.0 * r.adc_code_x;
  sim::LibraryController lib(sc.controller, sc.chain);
  Recorder rl(lib), rc(c);
  sim::simulate(sc, opt, rl, r.library);
  sim::simulate(sc, opt, rc, r.c);
  const auto& a = r.library.trace;
  const auto& b = r.c.trace;
  const std::size_t n = std::min(a.size(), b.size());
  for (std::size_t i = 0; i < n; ++i) {
    const double d = std::fabs(a.x[i] - b.x[i]);
    if (d > r.max_dx || std::isnan(d)) {
      r.max_dx = std::isnan(d) ? HUGE_VAL : d;
      r.t_max_dx = a.t[i];
    }
  }
  const std::size_t ns = std::min(rl.cmds.size(), rc.cmds.size());
  r.samples = static_cast<long>(ns);
  const auto& dac = sc.chain.dac.conv;
  for (std::size_t i = 0; i < ns; ++i) {
    const double ka = dac_code(dac, rl.cmds[i]), kb = dac_code(dac, rc.cmds[i]);
    if (dac.bits > 0 ? ka != kb : std::fabs(ka - kb) > 1e-6) {
      if (r.first_dac_differ < 0) r.first_dac_differ = static_cast<long>(i);
      ++r.dac_differ;
    }
  }
  if (r.library.status != r.c.status || a.size() != b.size()) {
    r.differ = true;
    r.reason = fmt::format("the runs end differently (library: {}; C: {})",
                           r.library.message.empty() ? "ok" : r.library.message, r.c.message.empty() ? "ok" : r.c.message);
  } else if (!(r.max_dx <= r.allowed_dx)) {
    r.differ = true;
    r.reason = fmt::format("x differs by {} ({:.3g} % of the stroke) at t = {}, more than the allowed {}", units::format(r.max_dx, "m"),
                           100.0 * r.max_dx_fraction(), units::format(r.t_max_dx, "s"), allowance_text(r));
  }
  return r;
}

std::string comparison_text(const Comparison& cmp) {
  std::string s = fmt::format(
      "library vs C: largest x difference {} ({:.3g} % of the stroke), {} of {} samples with a different DAC code: {}\n",
      units::format(cmp.max_dx, "m"), 100.0 * cmp.max_dx_fraction(), cmp.dac_differ, cmp.samples,
      cmp.differ ? "differ: " + cmp.reason : "agree within " + allowance_text(cmp));
  if (cmp.first_dac_differ >= 0) s += fmt::format("  first different DAC code at sample {}\n", cmp.first_dac_differ);
  const std::size_t n = std::min(cmp.library.metrics.size(), cmp.c.metrics.size());
  if (n == 0) return s;
  s += fmt::format("  {:<5} {:<11} {:>12} {:>12} {:>12} {:>12}\n", "move", "", "t_sw", "rise", "overshoot", "undershoot");
  for (std::size_t k = 0; k < n; ++k) {
    const auto& a = cmp.library.metrics[k];
    const auto& b = cmp.c.metrics[k];
    s += fmt::format("  {:<5} {:<11} {:>12} {:>12} {:>12} {:>12}\n", k, "library", metric_text(a.t_sw, "s"),
                     metric_text(a.rise, "s"), metric_text(a.overshoot_pct, "%"), metric_text(a.undershoot_pct, "%"));
    s += fmt::format("  {:<5} {:<11} {:>12} {:>12} {:>12} {:>12}\n", "", "C", metric_text(b.t_sw, "s"),
                     metric_text(b.rise, "s"), metric_text(b.overshoot_pct, "%"), metric_text(b.undershoot_pct, "%"));
    auto rel = [](double x, double y) {
      const double d = relative_difference(x, y);
      return std::isfinite(d) ? fmt::format("{:.3g} %", 100.0 * d) : std::string("-");
    };
    s += fmt::format("  {:<5} {:<11} {:>12} {:>12} {:>12} {:>12}\n", "", "difference", rel(a.t_sw, b.t_sw),
                     rel(a.rise, b.rise), rel(a.overshoot_pct, b.overshoot_pct), rel(a.undershoot_pct, b.undershoot_pct));
  }
  return s;
}

}  // namespace piezo::codegen
