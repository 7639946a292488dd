#include "lti/plant_model.hpp"

#include <cmath>
#include <stdexcept>

namespace piezo::lti {

Rational actuator_tf(const model::ActuatorParams& p) {
  // Eq. 4.2: G(s) = T / (R C m s^3 + (m + R C b) s^2 + (T^2 R + b + R C k) s + k), s = w0 sigma.
  const double w0 = std::sqrt(p.k / p.m);
  Rational g;
  g.domain = Domain::continuous;
  g.w0 = w0;
  g.num = {p.T / p.k};
  g.den = {p.R * p.C * p.m * w0 * w0 * w0 / p.k, (p.m + p.R * p.C * p.b) * w0 * w0 / p.k,
           (p.T * p.T * p.R + p.b + p.R * p.C * p.k) * w0 / p.k, 1.0};
  return g;
}

void actuator_tf_s(const model::ActuatorParams& p, Poly& num, Poly& den) {
  num = {p.T};
  den = {p.R * p.C * p.m, p.m + p.R * p.C * p.b, p.T * p.T * p.R + p.b + p.R * p.C * p.k, p.k};
}

StateSpace plant_state_space(const Scenario& sc, bool chain_dynamics) {
  const auto& p = sc.actuator;
  const auto& ch = sc.chain;
  if (!(ch.x_max > 0.0)) throw std::invalid_argument("chain.mapping.x_max must be > 0 for the linear analysis");
  const double w0 = std::sqrt(p.k / p.m);
  const double shift = ch.shift.enabled ? ch.shift.gain : 1.0;
  const double g_in = ch.v_span / ch.x_max * shift * ch.amp.gain;  // [V/m] from u to V_amp
  const double v_ref = std::abs(ch.v_span * shift * ch.amp.gain) > 0 ? std::abs(ch.v_span * shift * ch.amp.gain) : 1.0;
  const double x_ref = p.T * v_ref / p.k;

  const bool amp_pole = chain_dynamics && ch.amp.bandwidth_hz > 0.0;
  const bool sen_pole = chain_dynamics && ch.sensor.enabled && ch.sensor.bandwidth_hz > 0.0;
  const bool div_pole = chain_dynamics && ch.divider.enabled && ch.divider.bandwidth_hz > 0.0;
  const int n = 3 + amp_pole + sen_pole + div_pole;
  StateSpace ss;
  ss.domain = Domain::continuous;
  ss.w0 = w0;
  ss.A = Eigen::MatrixXd::Zero(n, n);
  ss.B = Eigen::VectorXd::Zero(n);
  ss.C = Eigen::RowVectorXd::Zero(n);
  int i = 0;
  const int ia = amp_pole ? i++ : -1;
  const int ic = i++, iv = i++, ix = i++;
  const int is = sen_pole ? i++ : -1;
  const int id = div_pole ? i++ : -1;

  const double a_rc = 1.0 / (p.R * p.C * w0);
  if (amp_pole) {
    const double wa = 2.0 * M_PI * ch.amp.bandwidth_hz / w0;
    ss.A(ia, ia) = -wa;
    ss.B(ia) = wa * g_in / v_ref;
    ss.A(ic, ia) = a_rc;
  } else {
    ss.B(ic) = a_rc * g_in / v_ref;
  }
  // Eq. 3.4 in scaled units: Vc' = (V_in - Vc)/(RC) - (T/C) v; m v' = T Vc - b v - k x; x' = v.
  ss.A(ic, ic) = -a_rc;
  ss.A(ic, iv) = -(p.T / p.C) * x_ref / v_ref;
  ss.A(iv, ic) = p.T * v_ref / (p.k * x_ref);  // = 1 by the choice of x_ref
  ss.A(iv, iv) = -p.b / (p.m * w0);
  ss.A(iv, ix) = -1.0;
  ss.A(ix, iv) = 1.0;
  int out = ix;
  if (sen_pole) {
    const double ws = 2.0 * M_PI * ch.sensor.bandwidth_hz / w0;
    ss.A(is, is) = -ws;
    ss.A(is, out) = ws;
    out = is;
  }
  if (div_pole) {
    const double wd = 2.0 * M_PI * ch.divider.bandwidth_hz / w0;
    ss.A(id, id) = -wd;
    ss.A(id, out) = wd;
    out = id;
  }
  // The controller inverts the nominal sensor and divider gains (position_from_adc), so the
  // measured position equals x at DC.
  ss.C(out) = x_ref;
  return ss;
}

}  // namespace piezo::lti
