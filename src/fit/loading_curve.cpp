#include "fit/loading_curve.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "fit/least_squares.hpp"

namespace piezo::fit {

void LoadingCurveOptions::validate() const {
  if (!(top_fraction > 0 && top_fraction <= 1))
    throw std::invalid_argument(fmt::format("loading curve: top_fraction = {} must be in (0, 1]", top_fraction));
  if (min_points < 3) throw std::invalid_argument(fmt::format("loading curve: min_points = {} must be at least 3", min_points));
  if (!(stiffness_std_error >= 0) || !std::isfinite(stiffness_std_error))
    throw std::invalid_argument(fmt::format("loading curve: stiffness_std_error = {} must be >= 0", stiffness_std_error));
}

LoadingCurveResult loading_curve(std::span<const double> voltage, std::span<const double> displacement, double stiffness,
                                 const LoadingCurveOptions& options) {
  options.validate();
  if (!(stiffness > 0) || !std::isfinite(stiffness))
    throw std::invalid_argument(fmt::format("loading curve: stiffness k = {} N/m must be > 0", stiffness));
  if (voltage.size() != displacement.size())
    throw std::invalid_argument(fmt::format("loading curve: {} voltage and {} displacement samples", voltage.size(), displacement.size()));
  for (std::size_t i = 0; i < voltage.size(); ++i)
    if (!std::isfinite(voltage[i]) || !std::isfinite(displacement[i]))
      throw std::invalid_argument(fmt::format("loading curve: sample {} is not finite (V = {}, x = {})", i, voltage[i], displacement[i]));
  if (voltage.size() < options.min_points)
    throw std::invalid_argument(fmt::format("loading curve: {} samples, at least {} needed", voltage.size(), options.min_points));

  // The rising branch ends at the first maximum of the voltage.
  const auto imax = static_cast<std::size_t>(std::max_element(voltage.begin(), voltage.end()) - voltage.begin());
  const double vmax = voltage[imax];
  const double vmin = *std::min_element(voltage.begin(), voltage.begin() + static_cast<std::ptrdiff_t>(imax) + 1);
  if (imax == 0 || !(vmax > vmin))
    throw std::invalid_argument(fmt::format("loading curve: the drive voltage does not rise (maximum {} V at sample {})", vmax, imax));
  const double v_from = vmax - options.top_fraction * (vmax - vmin);

  // Centred sums over the window (two passes: means, then moments).
  std::size_t n = 0;
  double mv = 0, mx = 0;
  for (std::size_t i = 0; i <= imax; ++i)
    if (voltage[i] >= v_from) {
      ++n;
      mv += voltage[i];
      mx += displacement[i];
    }
  if (n < options.min_points)
    throw std::invalid_argument(fmt::format("loading curve: {} samples between {:.4g} V and {:.4g} V on the rising branch, at least {} needed",
                                            n, v_from, vmax, options.min_points));
  mv /= static_cast<double>(n);
  mx /= static_cast<double>(n);
  double svv = 0, svx = 0;
  for (std::size_t i = 0; i <= imax; ++i)
    if (voltage[i] >= v_from) {
      svv += (voltage[i] - mv) * (voltage[i] - mv);
      svx += (voltage[i] - mv) * (displacement[i] - mx);
    }
  if (!(svv > 0))
    throw std::invalid_argument(fmt::format("loading curve: the voltage is constant in the window {:.4g} .. {:.4g} V", v_from, vmax));
  LoadingCurveResult r;
  r.slope = svx / svv;
  r.intercept = mx - r.slope * mv;
  if (!(r.slope > 0))
    throw std::invalid_argument(fmt::format("loading curve: the displacement does not rise with the voltage near the top (slope {:.4g} m/V); check the sensor polarity", r.slope));
  double ssr = 0;
  for (std::size_t i = 0; i <= imax; ++i)
    if (voltage[i] >= v_from) {
      const double e = displacement[i] - (r.intercept + r.slope * voltage[i]);
      ssr += e * e;
    }
  r.points = n;
  r.v_from = v_from;
  r.v_to = vmax;
  r.residual_rms = std::sqrt(ssr / static_cast<double>(n));
  r.slope_std_error = std::sqrt(ssr / static_cast<double>(n - 2) / svv);
  r.T_em = r.slope * stiffness;
  r.T_em_std_error = std::hypot(stiffness * r.slope_std_error, r.slope * options.stiffness_std_error);
  return r;
}

void HysteresisFitOptions::validate() const {
  if (elements < 1 || elements > 16)
    throw std::invalid_argument(fmt::format("MRC elements: N = {} must be 1 to 16", elements));
  if (!(capacitance > 0) || !std::isfinite(capacitance))
    throw std::invalid_argument(fmt::format("loading curve: capacitance C = {} F must be > 0", capacitance));
  if (!(stroke > 0) || !std::isfinite(stroke))
    throw std::invalid_argument(fmt::format("loading curve: stroke = {} m must be > 0", stroke));
}

double measured_loop_width(std::span<const double> v, std::span<const double> x) {
  const auto imax = static_cast<std::size_t>(std::max_element(v.begin(), v.end()) - v.begin());
  double w = 0.0;
  for (std::size_t i = 0; i <= imax; ++i) {
    // The falling sample pair that brackets v[i] (the falling branch's voltage decreases).
    for (std::size_t j = imax; j + 1 < v.size(); ++j) {
      const double a = v[j], b = v[j + 1];
      if ((a >= v[i] && b <= v[i]) && a != b) {
        const double xf = x[j] + (x[j + 1] - x[j]) * (a - v[i]) / (a - b);
        w = std::max(w, std::fabs(xf - x[i]));
        break;
      }
    }
  }
  return w;
}

namespace {

/// The quasi-static loop of eq. 5.1 with the parameters theta = [T, k_1..k_N, v_1..v_N]: x at
/// every voltage sample, from the virgin state.
void model_curve(std::span<const double> voltage, double k, double C, const double* theta, int n,
                 std::vector<model::MaxwellElement>& el, std::vector<double>& s, double* x) {
  const double T = theta[0];
  for (int i = 0; i < n; ++i) el[static_cast<std::size_t>(i)] = {theta[1 + i], theta[1 + n + i]};
  std::fill(s.begin(), s.end(), 0.0);
  const double c = C + T * T / k;
  for (std::size_t j = 0; j < voltage.size(); ++j)
    x[j] = T / k * model::maxwell::static_charge(el, s, c, 0.0, voltage[j]) / c;
}

}  // namespace

HysteresisFitResult loading_curve_hysteresis(std::span<const double> voltage, std::span<const double> displacement,
                                             double stiffness, const HysteresisFitOptions& options) {
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  // The checks and the start of T: the slope at the top, where every element slips.
  const LoadingCurveResult top = loading_curve(voltage, displacement, stiffness);
  const int n = options.elements;
  const double k = stiffness, C = options.capacitance;
  const double T0 = top.T_em;
  const double vmax = top.v_to;
  const double vsum0 = std::clamp(-top.intercept / top.slope, 1e-3 * vmax, 0.5 * vmax);
  const double c0 = C + T0 * T0 / k;
  const double q_top = c0 * (vmax - vsum0);
  fit::Problem pb;
  pb.parameters.push_back({"T", T0, 0.5 * T0, 2.0 * T0});
  for (int i = 0; i < n; ++i) {
    // Break charges q_i = v_i / k_i from 3 % to 60 % of the top charge, geometric.
    const double f = n == 1 ? 0.2 : 0.03 * std::pow(20.0, static_cast<double>(i) / (n - 1));
    const double v = vsum0 / n, q = f * q_top;
    pb.parameters.push_back({fmt::format("k[{}]", i), v / q, 1e-4 * vmax / q_top, 1e4 * vmax / q_top});
  }
  for (int i = 0; i < n; ++i) pb.parameters.push_back({fmt::format("v_break[{}]", i), vsum0 / n, 1e-5 * vmax, 0.5 * vmax});
  pb.num_residuals = voltage.size();
  std::vector<model::MaxwellElement> el(static_cast<std::size_t>(n));
  std::vector<double> s(static_cast<std::size_t>(n)), xm(voltage.size());
  pb.residuals = [&](const double* theta, double* r) {
    model_curve(voltage, k, C, theta, n, el, s, xm.data());
    for (std::size_t j = 0; j < xm.size(); ++j) r[j] = xm[j] - displacement[j];
    return true;
  };
  fit::ResidualBlock blk;
  blk.name = "x";
  blk.measured.assign(displacement.begin(), displacement.end());
  pb.blocks.push_back(blk);
  fit::Options fo;
  fo.seed = options.seed;
  const fit::Summary sm = fit::solve(pb, fo);

  HysteresisFitResult r;
  r.T_em = sm.theta[0];
  r.T_em_std_error = sm.parameters[0].std_error;
  std::vector<std::size_t> order(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) order[static_cast<std::size_t>(i)] = static_cast<std::size_t>(i);
  auto qb = [&](std::size_t i) { return sm.theta[1 + n + i] / sm.theta[1 + i]; };
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return qb(a) < qb(b); });
  for (std::size_t i : order) {
    r.elements.push_back({sm.theta[1 + i], sm.theta[1 + n + i]});
    r.k_std_error.push_back(sm.parameters[1 + i].std_error);
    r.v_break_std_error.push_back(sm.parameters[1 + n + i].std_error);
  }
  model::ActuatorParams p;
  p.T = r.T_em;
  p.k = k;
  p.C = C;
  p.hysteresis = model::Hysteresis::maxwell;
  p.elements = r.elements;
  r.loop_width_m = model::maxwell::loop_width(p, std::vector<double>(r.elements.size(), 0.0), vmax);
  r.loop_width_pct = 100.0 * r.loop_width_m / options.stroke;
  r.measured_loop_width_m = measured_loop_width(voltage, displacement);
  r.residual_rms = std::sqrt(sm.ssr / static_cast<double>(voltage.size()));
  r.points = voltage.size();
  r.termination = sm.termination;
  r.message = sm.message;
  r.evaluations = sm.evaluations.total();
  r.warnings = sm.warnings;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace piezo::fit
