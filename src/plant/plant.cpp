#include "plant/plant.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/LU>

namespace piezo::plant {

Description describe(const model::ActuatorParams& p, const chain::SignalChain& c, InputAt at) {
  Description d;
  d.at = at;
  auto& A = d.A;
  auto& B = d.B;
  auto& C = d.C;
  auto& D = d.D;
  d.w_amp = at == InputAt::amplifier_target ? 2.0 * M_PI * c.amp.bandwidth_hz : 0.0;
  d.w_sensor = c.sensor.enabled ? 2.0 * M_PI * c.sensor.bandwidth_hz : 0.0;
  d.w_divider = c.divider.enabled ? 2.0 * M_PI * c.divider.bandwidth_hz : 0.0;
  const double sg = c.sensor.enabled ? c.sensor.gain : 1.0;     // [V/m]
  const double off = c.sensor.enabled ? c.sensor.offset : 0.0;  // [V]
  const double dr = c.divider.enabled ? c.divider.ratio : 1.0;

  // Voltage in front of R_damp: the amplifier state, or the input itself.
  Eigen::Matrix<double, 1, kStates> vamp_y = Eigen::Matrix<double, 1, kStates>::Zero();
  Eigen::Matrix<double, 1, kInputs> vamp_u = Eigen::Matrix<double, 1, kInputs>::Zero();
  if (at == InputAt::amplifier_target && d.w_amp > 0.0) {
    d.active[kVamp] = true;
    A(kVamp, kVamp) = -d.w_amp;  // V_amp' = w_a (V - V_amp)
    B(kVamp, kInV) = d.w_amp;
    vamp_y(kVamp) = 1.0;
  } else {
    vamp_u(kInV) = 1.0;
  }

  d.active[kVel] = d.active[kPos] = true;
  d.r_loop = p.R;
  if (at == InputAt::terminals) {
    // Vc = V imposed: eq. 5.2 driven directly, I = dq/dt = T v + C dV/dt (q = C Vc + T x).
    B(kVel, kInV) = p.T / p.m;
    D(kOutVamp, kInV) = 1.0;
    D(kOutVc, kInV) = 1.0;
    C(kOutCurrent, kVel) = p.T;
  } else {
    // Drive-loop resistance: R_damp plus the amplifier's output resistance (ch. 7.1).
    const bool amp = at == InputAt::amplifier_target;
    d.r_loop = amp ? p.R + c.amp.r_out : p.R;
    d.l_out = amp ? c.amp.l_out : 0.0;
    const double R = d.r_loop;
    d.active[kVc] = true;
    A(kVc, kVel) = -p.T / p.C;
    A(kVel, kVc) = p.T / p.m;
    C.row(kOutVamp) = vamp_y;
    D.row(kOutVamp) = vamp_u;
    C(kOutVc, kVc) = 1.0;
    if (d.l_out > 0.0) {
      // Output inductance: L I' = V_amp - (R + r_out) I - Vc, C Vc' = I - T v (eq. 5.1 with L).
      d.active[kIout] = true;
      const double L = d.l_out;
      A.row(kIout) += vamp_y / L;
      B.row(kIout) += vamp_u / L;
      A(kIout, kIout) = -R / L;
      A(kIout, kVc) = -1.0 / L;
      A(kVc, kIout) = 1.0 / p.C;
      C(kOutCurrent, kIout) = 1.0;
    } else {
      // Eq. 3.4 row 1 (with 1/(RC), see model/actuator.hpp): Vc' = (V_amp - Vc)/(RC) - (T/C) v.
      const double g = 1.0 / (R * p.C);
      A.row(kVc) += g * vamp_y;
      B.row(kVc) += g * vamp_u;
      A(kVc, kVc) = -g;
      // I = (V_amp - Vc)/R (eq. 5.1 with H = 0).
      C.row(kOutCurrent) = vamp_y / R;
      D.row(kOutCurrent) = vamp_u / R;
      C(kOutCurrent, kVc) = -1.0 / R;
    }
  }
  // Eq. 5.2: m v' = T Vc - b v - k x + F_ext; x' = v.
  A(kVel, kVel) = -p.b / p.m;
  A(kVel, kPos) = -p.k / p.m;
  B(kVel, kInForce) = 1.0 / p.m;
  A(kPos, kVel) = 1.0;
  C(kOutX, kPos) = 1.0;
  C(kOutTravel, kPos) = 1.0;
  D(kOutTravel, kInBase) = 1.0;
  C(kOutVel, kVel) = 1.0;

  // Sensor: input off + sg (x + x_base); first-order stage or algebraic.
  Eigen::Matrix<double, 1, kStates> sen_y = Eigen::Matrix<double, 1, kStates>::Zero();
  Eigen::Matrix<double, 1, kInputs> sen_u = Eigen::Matrix<double, 1, kInputs>::Zero();
  if (d.w_sensor > 0.0) {
    d.active[kVsen] = true;
    A(kVsen, kVsen) = -d.w_sensor;
    A(kVsen, kPos) = d.w_sensor * sg;
    B(kVsen, kInOne) = d.w_sensor * off;
    B(kVsen, kInBase) = d.w_sensor * sg;
    sen_y(kVsen) = 1.0;
  } else {
    sen_y(kPos) = sg;
    sen_u(kInOne) = off;
    sen_u(kInBase) = sg;
  }
  C.row(kOutVsensor) = sen_y;
  D.row(kOutVsensor) = sen_u;
  // Divider: input dr V_sensor; first-order stage or algebraic.
  if (d.w_divider > 0.0) {
    d.active[kVdiv] = true;
    A(kVdiv, kVdiv) = -d.w_divider;
    A.row(kVdiv) += d.w_divider * dr * sen_y;
    B.row(kVdiv) += d.w_divider * dr * sen_u;
    C(kOutVadc, kVdiv) = 1.0;
  } else {
    C.row(kOutVadc) = dr * sen_y;
    D.row(kOutVadc) = dr * sen_u;
  }
  // x_sensed = (V_adc / dr - off) / sg: the nominal inverse the controller applies.
  C.row(kOutXsensed) = C.row(kOutVadc) / (dr * sg);
  D.row(kOutXsensed) = D.row(kOutVadc) / (dr * sg);
  D(kOutXsensed, kInOne) -= off / sg;
  return d;
}

int Description::order() const {
  int n = 0;
  for (bool a : active) n += a ? 1 : 0;
  return n;
}

StateVector Description::equilibrium(const InputVector& u) const {
  int idx[kStates];
  const int n = order();
  for (int i = 0, j = 0; i < kStates; ++i)
    if (active[i]) idx[j++] = i;
  Eigen::MatrixXd Aa(n, n);
  Eigen::VectorXd rhs(n);
  const StateVector bu = B * u;
  for (int r = 0; r < n; ++r) {
    rhs(r) = -bu(idx[r]);
    for (int c = 0; c < n; ++c) Aa(r, c) = A(idx[r], idx[c]);
  }
  // The SI entries span ~10 decades: equilibrate rows and columns before the solve.
  Eigen::VectorXd rs(n), cs(n);
  for (int r = 0; r < n; ++r) rs(r) = 1.0 / std::max(Aa.row(r).cwiseAbs().maxCoeff(), 1e-300);
  Aa = rs.asDiagonal() * Aa;
  for (int c = 0; c < n; ++c) cs(c) = 1.0 / std::max(Aa.col(c).cwiseAbs().maxCoeff(), 1e-300);
  Aa = Aa * cs.asDiagonal();
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(Aa);
  Eigen::VectorXd z = lu.solve(rs.asDiagonal() * rhs);
  z += lu.solve(rs.asDiagonal() * rhs - Aa * z);  // one step of iterative refinement
  const Eigen::VectorXd ya = cs.asDiagonal() * z;
  if (!ya.allFinite()) throw std::invalid_argument("plant: no equilibrium (singular A: k must be > 0)");
  StateVector y = StateVector::Zero();
  for (int r = 0; r < n; ++r) y(idx[r]) = ya(r);
  return y;
}

}  // namespace piezo::plant
