#include "lti/loop_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

#include "plant/state_space.hpp"

namespace piezo::lti {

void AnalysisOptions::validate() const {
  auto bad = [](const std::string& m) { throw std::invalid_argument("analysis." + m); };
  if (!(prewarp_hz >= 0.0) || !std::isfinite(prewarp_hz)) bad("prewarp: expected a frequency >= 0 Hz");
  if (plant_delay_samples < 0 || plant_delay_samples > 100) bad("delay_samples: expected 0..100");
  if (!(f_min_hz > 0.0)) bad("f_min: expected a frequency > 0 Hz");
  if (!(f_max_hz >= 0.0) || (f_max_hz > 0.0 && f_max_hz <= f_min_hz)) bad("f_max: expected 0 (auto) or > f_min");
  if (bode_points != 0 && (bode_points < 2 || bode_points > 1000000)) bad("bode_points: expected 2..1000000");
  if (!(step_duration > 0.0) || step_duration > 100.0) bad("step_duration: expected 0 < t <= 100 s");
  if (!(settling_band > 0.0 && settling_band < 1.0)) bad("settling_band: expected 0 < band < 1");
  if (root_locus && !(rl_gain_min > 0.0 && rl_gain_max > rl_gain_min)) bad("root_locus: expected 0 < gain_min < gain_max");
  if (root_locus && (rl_points < 2 || rl_points > 100000)) bad("root_locus.points: expected 2..100000");
}

std::vector<Root> describe_roots(const Rational& r, const Poly& p) {
  std::vector<Root> out;
  for (const Complex& x : r.domain == Domain::discrete ? poly_roots_z(p) : poly_roots(p)) {
    Root q;
    q.v = r.domain == Domain::continuous ? x * r.w0 : x;
    q.s = to_s_plane(r, x);
    if (r.domain == Domain::discrete) q.radius = std::abs(x);
    const double mag = std::abs(q.s);
    if (std::isfinite(mag)) {
      q.wn_hz = mag / (2.0 * M_PI);
      q.zeta = mag > 0.0 ? -q.s.real() / mag : NAN;
    }
    out.push_back(q);
  }
  std::sort(out.begin(), out.end(), [](const Root& a, const Root& b) {
    if (a.wn_hz != b.wn_hz) return a.wn_hz < b.wn_hz;
    return a.v.imag() > b.v.imag();
  });
  return out;
}

StepResult step_response(const Rational& T, double duration, double band) {
  StepResult st;
  st.final_value = T.dc_gain();
  std::vector<double>& t = st.t;
  std::vector<double>& y = st.y;
  // Discrete: the difference equation of T itself. Continuous: exact ZOH samples of T(s).
  Rational Td = T;
  double dt = T.Ts;
  if (T.domain == Domain::continuous) {
    dt = duration / 2000.0;
    Td = to_rational(c2d(to_state_space(T), dt, C2dOptions{Method::zoh, 0.0}));
  }
  const std::size_t n = static_cast<std::size_t>(std::floor(duration / dt + 1e-9)) + 1;
  const Poly den = poly_trim(Td.den, 0.0);
  Poly num(den.size(), 0.0);
  const Poly nt = poly_trim(Td.num, 0.0);
  for (std::size_t i = 0; i < nt.size(); ++i) num[num.size() - nt.size() + i] = nt[i] / den[0];
  const std::size_t order = den.size() - 1;
  std::vector<double> s(order + 1, 0.0);
  t.resize(n);
  y.resize(n);
  const double limit = 1e6 * std::max(1.0, std::abs(st.final_value));
  std::size_t k = 0;
  for (; k < n; ++k) {
    const double u = 1.0;
    const double yk = num[0] * u + s[0];
    for (std::size_t i = 0; i < order; ++i) s[i] = num[i + 1] * u - den[i + 1] / den[0] * yk + s[i + 1];
    t[k] = static_cast<double>(k) * dt;
    y[k] = yk;
    if (!std::isfinite(yk) || std::abs(yk) > limit) {
      ++k;
      break;
    }
  }
  t.resize(k);
  y.resize(k);
  st.bounded = k == n;
  if (st.bounded && std::isfinite(st.final_value) && st.final_value != 0.0 && n > 2) {
    metrics::CurveView cv;
    cv.t = t.data();
    cv.y = y.data();
    cv.n = n;
    st.m = metrics::evaluate(cv, 0.0, t.back(), 0.0, st.final_value, metrics::Options{band});
  }
  return st;
}

namespace {
// C(z) of the controller object, its computation delay included.
Rational controller_tf(const control::Controller& ctl) {
  const control::ZTransferFunction c = ctl.transfer_function();
  Rational r;
  r.domain = Domain::discrete;
  r.Ts = c.Ts;
  r.num = c.num;
  r.den = c.den;
  return r;
}

Rational gain_tf(double k, const Rational& like) {
  Rational r = like;
  r.num = {k};
  r.den = {1.0};
  return r;
}
}  // namespace

AnalysisResult analyze(const Scenario& sc, const AnalysisOptions& opt) {
  opt.validate();
  AnalysisResult res;
  res.options = opt;
  const StateSpace ss = plant::plant_state_space(sc, opt.chain_dynamics);
  res.plant_continuous = to_rational(ss);
  res.plant_bandwidth_hz = bandwidth(res.plant_continuous) / (2.0 * M_PI);
  res.plant_peak = peak_gain(res.plant_continuous);

  const control::Controller& ctl = sc.controller;
  const bool feedforward = ctl.structure() == control::Structure::feedforward;
  res.feedback = !feedforward;
  if (feedforward)
    res.notes.push_back(
        "open-loop controller: poles, stability and step are those of r -> y = C G; the margins are those C G "
        "would have under unity feedback (Table 4.1 convention)");
  if (opt.domain == Domain::discrete) {
    const double Ts = ctl.sample_time();
    // The computation delay (ADC sample to DAC update) is a fractional input delay of the plant.
    res.plant = with_delay(c2d_tf(ss, Ts, C2dOptions{opt.method, opt.prewarp_hz, ctl.computation_delay()}),
                           opt.plant_delay_samples);
    res.controller = controller_tf(ctl);
  } else {
    if (ctl.delay_samples() != 0)
      throw std::invalid_argument(fmt::format(
          "analysis.domain continuous: the controller's {} sample(s) of delay have no rational continuous "
          "equivalent; use the discrete domain",
          ctl.delay_samples()));
    if (opt.plant_delay_samples != 0)
      throw std::invalid_argument("analysis.delay_samples: a sample delay needs the discrete domain");
    if (ctl.computation_delay() > 0.0)
      throw std::invalid_argument("controller.computation_delay: a computation delay needs the discrete domain");
    res.plant = res.plant_continuous;
    if (ctl.sections().empty()) {
      res.controller = gain_tf(ctl.gain(), res.plant);
    } else {
      // The continuous analogue of the digital controller (Table 4.2 analyses s-domain ones).
      res.controller = d2c_tustin(controller_tf(ctl), res.plant.w0);
      res.notes.push_back("continuous domain: C(s) is the inverse-Tustin equivalent of C(z)");
    }
  }
  res.controller.validate("controller C(z)");
  res.plant.validate("plant G");
  res.loop = series(res.controller, res.plant);
  res.loop.validate("loop L = C G");
  // r -> y: T = L/(1+L) with feedback; C G itself for a feed-forward (open-loop) controller.
  res.closed = feedforward ? res.loop : closed_loop(res.loop);
  res.sens = sensitivity(res.loop);

  res.margins = all_margins(res.loop);
  res.poles = describe_roots(res.closed, res.closed.den);
  res.zeros = describe_roots(res.closed, res.closed.num);
  res.plant_poles = describe_roots(res.plant, res.plant.den);
  res.plant_zeros = describe_roots(res.plant, res.plant.num);
  res.controller_poles = describe_roots(res.controller, res.controller.den);
  res.controller_zeros = describe_roots(res.controller, res.controller.num);
  // Stability from the closed-loop poles; the dominant one decays slowest (largest Re s).
  double radius = 0.0, real = -HUGE_VAL, slowest = -HUGE_VAL;
  for (std::size_t i = 0; i < res.poles.size(); ++i) {
    const Root& p = res.poles[i];
    radius = std::max(radius, std::abs(p.v));
    real = std::max(real, p.s.real());
    if (p.v.imag() >= 0.0 && p.s.real() > slowest) {
      slowest = p.s.real();
      res.dominant = static_cast<int>(i);
    }
  }
  if (opt.domain == Domain::discrete) {
    res.max_pole_radius = radius;
    res.stable = radius < 1.0;
  } else {
    res.max_pole_real = real;
    res.stable = real < 0.0;
  }
  if (res.stable) {
    res.bandwidth_hz = bandwidth(res.closed) / (2.0 * M_PI);
    res.closed_loop_peak = peak_gain(res.closed);
    if (res.feedback) res.sensitivity_peak = peak_gain(res.sens);
  }

  res.step = step_response(res.closed, opt.step_duration, opt.settling_band);
  if (!res.stable) {  // a slowly growing response is not a step response: no metrics
    res.step.bounded = false;
    res.step.m = metrics::MoveMetrics{};
  }

  if (opt.bode_points > 0) {
    const double fmax = opt.f_max_hz > 0.0 ? opt.f_max_hz
                        : opt.domain == Domain::discrete ? 0.999 * 0.5 / res.plant.Ts : 100e3;  // z = -1 excluded
    const double l0 = std::log10(opt.f_min_hz), l1 = std::log10(fmax);
    res.bode.resize(static_cast<std::size_t>(opt.bode_points));
    for (int i = 0; i < opt.bode_points; ++i) {
      BodeRow& b = res.bode[static_cast<std::size_t>(i)];
      b.f_hz = std::pow(10.0, l0 + (l1 - l0) * i / (opt.bode_points - 1));
      const double w = 2.0 * M_PI * b.f_hz;
      b.Gc = res.plant_continuous.at(w);
      b.G = res.plant.at(w);
      b.C = res.controller.at(w);
      b.L = b.C * b.G;
      b.T = res.closed.at(w);
      b.S = res.sens.at(w);
    }
  }
  if (opt.root_locus) {
    for (int i = 0; i < opt.rl_points; ++i) {
      RootLocusPoint pt;
      pt.gain = opt.rl_gain_min * std::pow(opt.rl_gain_max / opt.rl_gain_min, double(i) / (opt.rl_points - 1));
      const Poly ch = poly_axpby(1.0, res.loop.den, pt.gain, res.loop.num);
      if (opt.domain == Domain::discrete) pt.poles = poly_roots_z(ch);
      else
        for (const Complex& r : poly_roots(ch)) pt.poles.push_back(r * res.loop.w0);
      res.root_locus.push_back(std::move(pt));
    }
  }
  if (opt.domain == Domain::discrete && ctl.delay_samples() > 0)
    res.notes.push_back(fmt::format("C(z) includes the controller's {} sample(s) of computation delay", ctl.delay_samples()));
  return res;
}

}  // namespace piezo::lti
