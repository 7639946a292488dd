#include "plant/state_space.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <variant>
#include <vector>

namespace piezo::plant {

double resonance_hz(const model::ActuatorParams& p) { return std::sqrt(p.k / p.m) / (2 * std::numbers::pi); }

double damping_ratio(const model::ActuatorParams& p) { return p.b / (2 * std::sqrt(p.k * p.m)); }

void actuator_tf_s(const model::ActuatorParams& p, lti::Poly& num, lti::Poly& den) {
  // Eq. 4.2: G(s) = T / (R C m s^3 + (m + R C b) s^2 + (T^2 R + b + R C k) s + k).
  num = {p.T};
  den = {p.R * p.C * p.m, p.m + p.R * p.C * p.b, p.T * p.T * p.R + p.b + p.R * p.C * p.k, p.k};
}

lti::Rational actuator_tf(const model::ActuatorParams& p) {
  // Eq. 4.2's coefficients (actuator_tf_s) in sigma = s / w0, divided by k.
  lti::Poly num, den;
  actuator_tf_s(p, num, den);
  const double w0 = std::sqrt(p.k / p.m);
  lti::Rational g;
  g.domain = lti::Domain::continuous;
  g.w0 = w0;
  g.num = {num[0] / p.k};
  g.den = {den[0] * w0 * w0 * w0 / p.k, den[1] * w0 * w0 / p.k, den[2] * w0 / p.k, den[3] / p.k};
  return g;
}

namespace {
/// The reference's levels up to the start of its last move (`path`, never empty) and where that
/// move ends (`x_end`): the operating point of the linearisations.
void reference_path(const Scenario& sc, std::vector<double>& path, double& x_end) {
  path.clear();
  x_end = 0.0;
  if (const auto* tr = std::get_if<reference::Trapezoid>(&sc.reference)) {
    path = {tr->x_start, tr->x_high};
    x_end = tr->x_low;
  } else if (const auto* st = std::get_if<reference::Step>(&sc.reference)) {
    path = {st->x0};
    x_end = st->x1;
  } else if (const auto* pw = std::get_if<reference::Pwl>(&sc.reference)) {
    path.assign(pw->x.begin(), pw->x.end());
    x_end = path.empty() ? 0.0 : path.back();
    if (!path.empty()) path.pop_back();
  }
  if (path.empty()) path = {0.0};
}
}  // namespace

StiffnessLinearisation stiffness_linearisation(const Scenario& sc) {
  StiffnessLinearisation s;
  const auto& p = sc.actuator;
  s.k = p.k;
  if (!p.asymmetric()) return s;
  s.active = true;
  std::vector<double> path;
  double x_end = 0.0;
  reference_path(sc, path, x_end);
  s.x_op = path.back();
  s.direction = x_end > s.x_op ? 1.0 : x_end < s.x_op ? -1.0 : 0.0;
  // Below x = 0, or at it with the move going into compression: the compression side's slope.
  s.compression = s.x_op < 0.0 || (s.x_op == 0.0 && s.direction < 0.0);
  if (s.compression) s.k = p.k_comp();
  return s;
}

HysteresisLinearisation hysteresis_linearisation(const Scenario& sc) {
  HysteresisLinearisation h;
  const auto& p = sc.actuator;
  if (p.hysteresis != model::Hysteresis::maxwell || p.elements.empty()) return h;
  h.active = true;
  h.elements = static_cast<int>(p.elements.size());
  std::vector<double> path;
  double x_end = 0.0;
  reference_path(sc, path, x_end);
  std::vector<double> s = model::maxwell::initial_slips(p);
  const double c = p.static_capacitance();
  double q = 0.0;
  for (double x : path) {
    q = c * p.k * x / p.T;  // static: k x = T Vc, q = c Vc
    model::maxwell::follow(p.elements, s, q);
  }
  h.x_op = path.back();
  h.direction = x_end > h.x_op ? 1.0 : x_end < h.x_op ? -1.0 : 0.0;
  h.h_op = model::maxwell::voltage(p.elements, s, q);
  h.v_op = q / c + h.h_op;
  for (std::size_t i = 0; i < p.elements.size(); ++i) {
    const auto& e = p.elements[i];
    const double v = e.k * (q - s[i]);
    const bool at_top = v >= e.v_break * (1.0 - 1e-9), at_bottom = v <= -e.v_break * (1.0 - 1e-9);
    const bool sticks = (!at_top && !at_bottom) || (at_top && h.direction < 0.0) || (at_bottom && h.direction > 0.0);
    if (sticks) {
      h.k_stick += e.k;
      ++h.sticking;
    }
  }
  return h;
}

void add_hysteresis_stiffness(Description& d, const model::ActuatorParams& p, double K) {
  if (K == 0.0 || d.at == InputAt::terminals) return;
  if (d.l_out > 0.0) {
    d.A(kIout, kVc) -= K * p.C / d.l_out;
    d.A(kIout, kPos) -= K * p.T / d.l_out;
  } else {
    d.A(kVc, kVc) -= K / d.r_loop;
    d.A(kVc, kPos) -= K * p.T / (d.r_loop * p.C);
  }
}

lti::StateSpace plant_state_space(const Scenario& sc, bool chain_dynamics) { return plant_state_space(sc, chain_dynamics, true); }

lti::StateSpace plant_state_space(const Scenario& sc, bool chain_dynamics, bool with_hysteresis) {
  const auto& p = sc.actuator;
  chain::SignalChain ch = sc.chain;
  if (!(ch.x_max > 0.0)) throw std::invalid_argument("chain.mapping.x_max must be > 0 for the linear analysis");
  if (!chain_dynamics) ch.amp.bandwidth_hz = ch.sensor.bandwidth_hz = ch.divider.bandwidth_hz = 0.0;
  Description d = describe(p, ch, InputAt::amplifier_target);
  if (with_hysteresis) add_hysteresis_stiffness(d, p, hysteresis_linearisation(sc).k_stick);
  // The two-slope spring: the slope of the side the operating point is on (eq. 5.2).
  if (p.asymmetric()) d.A(kVel, kPos) = -stiffness_linearisation(sc).k / p.m;

  const double w0 = std::sqrt(p.k / p.m);
  const double shift = ch.shift.enabled ? ch.shift.gain : 1.0;
  const double g_in = ch.v_span / ch.x_max * shift * ch.amp.gain;  // [V/m] from u to the amplifier target
  const double v_ref = std::abs(ch.v_span * shift * ch.amp.gain) > 0 ? std::abs(ch.v_span * shift * ch.amp.gain) : 1.0;
  const double x_ref = p.T * v_ref / p.k;
  const double sg = ch.sensor.enabled ? ch.sensor.gain : 1.0;
  const double dr = ch.divider.enabled ? ch.divider.ratio : 1.0;
  StateVector s;  // SI value of one scaled unit of each state
  s << v_ref, v_ref, w0 * x_ref, x_ref, sg * x_ref, dr * sg * x_ref, v_ref / d.r_loop;

  int idx[kStates];
  int n = 0;
  for (int i = 0; i < kStates; ++i)
    if (d.active[i]) idx[n++] = i;
  lti::StateSpace ss;
  ss.domain = lti::Domain::continuous;
  ss.w0 = w0;
  ss.A = Eigen::MatrixXd::Zero(n, n);
  ss.B = Eigen::VectorXd::Zero(n);
  ss.C = Eigen::RowVectorXd::Zero(n);
  // A_s = S^-1 A S / w0, B_s = S^-1 B g_in / w0, C_s = C S (diagonal S; tau = w0 t).
  for (int r = 0; r < n; ++r) {
    const int i = idx[r];
    for (int c = 0; c < n; ++c) ss.A(r, c) = d.A(i, idx[c]) * s(idx[c]) / (s(i) * w0);
    ss.B(r) = d.B(i, kInV) * g_in / (s(i) * w0);
    ss.C(r) = d.C(kOutXsensed, i) * s(i);
  }
  ss.D = d.D(kOutXsensed, kInV) * g_in;
  return ss;
}

}  // namespace piezo::plant
