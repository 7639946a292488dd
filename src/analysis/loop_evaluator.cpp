#include "analysis/loop_evaluator.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

#include "lti/discretize.hpp"
#include "plant/state_space.hpp"
#include "reference/trajectory.hpp"

namespace piezo::analysis {

using lti::Complex;
using lti::Domain;
using lti::PolyView;
using lti::RationalView;

Root describe_root(const RationalView& r, Complex x) {
  Root q;
  q.v = r.domain == Domain::continuous ? x * r.w0 : x;
  if (r.domain == Domain::continuous) q.s = x * r.w0;
  else q.s = std::abs(x) == 0.0 ? Complex(-std::numeric_limits<double>::infinity(), 0.0) : std::log(x) / r.Ts;
  if (r.domain == Domain::discrete) q.radius = std::abs(x);
  const double mag = std::abs(q.s);
  if (std::isfinite(mag)) {
    q.wn_hz = mag / (2.0 * M_PI);
    q.zeta = mag > 0.0 ? -q.s.real() / mag : NAN;
  }
  return q;
}

bool root_order(const Root& a, const Root& b) {
  if (a.wn_hz != b.wn_hz) return a.wn_hz < b.wn_hz;
  return a.v.imag() > b.v.imag();
}

namespace {

// Metrics of a unit step sampled at t (from 0) towards its final value: one call site for the
// evaluator and step_response().
metrics::MoveMetrics step_metrics(const double* t, const double* y, std::size_t n, double final_value, double band) {
  metrics::CurveView cv;
  cv.t = t;
  cv.y = y;
  cv.n = n;
  return metrics::evaluate(cv, 0.0, t[n - 1], 0.0, final_value, metrics::Options{band});
}

bool step_has_metrics(bool bounded, double final_value, std::size_t n) {
  return bounded && std::isfinite(final_value) && final_value != 0.0 && n > 2;
}

double blow_up_limit(double final_value) { return 1e6 * std::max(1.0, std::abs(final_value)); }

// Copies v into dst (capacity cap); returns its size.
std::size_t store(PolyView v, double* dst, std::size_t cap, const char* what) {
  if (v.size() > cap)
    throw std::invalid_argument(fmt::format("{}: degree {} exceeds the loop evaluator's {}", what, v.size() - 1,
                                            LoopEvaluator::kMaxOrder));
  if (v.data() != dst) std::memmove(dst, v.data(), v.size() * sizeof(double));
  return v.size();
}

}  // namespace

StepResult step_response(const lti::Rational& T, double duration, double band) {
  StepResult st;
  st.final_value = T.dc_gain();
  // Discrete: the difference equation of T itself. Continuous: exact ZOH samples of T(s).
  lti::Rational Td = T;
  double dt = T.Ts;
  if (T.domain == Domain::continuous) {
    dt = duration / 2000.0;
    Td = lti::to_rational(lti::c2d(lti::to_state_space(T), dt, lti::C2dOptions{lti::Method::zoh, 0.0}));
  }
  const std::size_t n = static_cast<std::size_t>(std::floor(duration / dt + 1e-9)) + 1;
  const std::vector<double> u(n, 1.0);
  st.y.resize(n);
  const std::size_t k = lti::filter(Td, u, st.y, blow_up_limit(st.final_value));
  st.y.resize(k);
  st.t.resize(k);
  for (std::size_t i = 0; i < k; ++i) st.t[i] = static_cast<double>(i) * dt;
  st.bounded = k == n;
  if (step_has_metrics(st.bounded, st.final_value, n))
    st.m = step_metrics(st.t.data(), st.y.data(), n, st.final_value, band);
  return st;
}

LoopEvaluator::LoopEvaluator(const Scenario& sc, const LoopOptions& loop, const ReportOptions& report)
    : loop_(loop), report_(report), band_(sc.metrics.settling_band), hcb_(sc.hcb) {
  loop_.validate();
  report_.validate();
  Ts_ = sc.controller.sample_time();
  // The plant: the scenario's linear plant when it has one, else the physical actuator and chain.
  if (sc.linear_plant) sc.linear_plant->require_model("the loop's poles, margins of a model and step responses");
  const bool linear_discrete = sc.linear_plant && sc.linear_plant->G.domain == Domain::discrete;
  const lti::StateSpace ss = sc.linear_plant ? (linear_discrete ? lti::StateSpace{} : lti::to_state_space(sc.linear_plant->G))
                                             : plant::plant_state_space(sc, loop_.chain_dynamics);
  plant_c_ = sc.linear_plant ? sc.linear_plant->G : lti::to_rational(ss);
  plant_bw_hz_ = lti::bandwidth(plant_c_) / (2.0 * M_PI);
  plant_peak_ = lti::peak_gain(plant_c_);
  if (loop_.domain == Domain::continuous) {
    if (sc.controller.computation_delay() > 0.0)
      throw std::invalid_argument("controller.computation_delay: a computation delay needs the discrete domain");
    if (linear_discrete)
      throw std::invalid_argument("analysis.domain continuous: the plant is discrete (plant.dt); use the discrete domain");
    plant_ = plant_c_;
    return;
  }
  if (linear_discrete) {
    if (sc.controller.computation_delay() > 0.0)
      throw std::invalid_argument("controller.computation_delay: a discrete plant (plant.dt) takes whole sample delays only "
                                  "(analysis.delay_samples)");
    if (!(std::abs(plant_c_.Ts - Ts_) <= 1e-9 * Ts_))
      throw std::invalid_argument(fmt::format("plant.dt: {} s differs from the controller's sample time {} s", plant_c_.Ts, Ts_));
    plant_ = lti::with_delay(plant_c_, loop_.plant_delay_samples);
  } else {
    // The computation delay (ADC sample to DAC update) is a fractional input delay of the plant.
    plant_ = lti::with_delay(
        lti::c2d_tf(ss, Ts_, lti::C2dOptions{loop_.method, loop_.prewarp_hz, sc.controller.computation_delay()}),
        loop_.plant_delay_samples);
  }
  plant_poles_z_ = lti::poly_roots_z(plant_.den);
  plant_zeros_z_ = lti::poly_roots_z(plant_.num);

  n_step_ = static_cast<std::size_t>(std::floor(report_.step_duration / Ts_ + 1e-9)) + 1;
  ones_.assign(n_step_, 1.0);
  step_y_.assign(n_step_, 0.0);
  step_t_.resize(n_step_);
  for (std::size_t i = 0; i < n_step_; ++i) step_t_[i] = static_cast<double>(i) * Ts_;

  // The reference as the co-simulation's controller samples it (the same generator, the same
  // t_n = n Ts): its last move that starts within simulation.t_end, then step_duration of it.
  // A first pass finds the moves, a second one keeps the samples of the window.
  const double eps_t = 1e-9 * Ts_;
  std::vector<reference::Move> moves;
  {
    reference::Generator gen(sc.reference, sc.resolved_triggers(), Ts_);
    for (long n = 0; static_cast<double>(n) * Ts_ <= report_.reference_end + eps_t; ++n) gen.sample(static_cast<double>(n) * Ts_);
    moves = gen.moves();
  }
  std::erase_if(moves, [&](const reference::Move& m) { return m.t_start > report_.reference_end; });
  if (moves.empty() || moves.back().x_end == moves.back().x_start) return;
  move_ = moves.back();
  has_move_ = true;
  const auto n0 = static_cast<std::size_t>(std::ceil(move_.t_start / Ts_ - 1e-9));
  const double span = move_.x_end - move_.x_start;
  move_r_.resize(n_step_);
  move_t_.resize(n_step_);
  move_y_.assign(n_step_, 0.0);
  move_is_step_ = true;
  reference::Generator gen(sc.reference, sc.resolved_triggers(), Ts_);
  for (std::size_t n = 0; n < n0 + n_step_; ++n) {
    const double x = gen.sample(static_cast<double>(n) * Ts_);
    if (n < n0) continue;
    const std::size_t k = n - n0;
    move_r_[k] = (x - move_.x_start) / span;
    move_t_[k] = static_cast<double>(n) * Ts_;
    if (move_r_[k] != 1.0) move_is_step_ = false;
  }
}

void LoopEvaluator::check_ts(double Ts) const {
  if (!(std::abs(Ts - Ts_) <= 1e-12 * Ts_))
    throw std::invalid_argument(
        fmt::format("controller sample time {} s differs from the {} s the plant was discretised at", Ts, Ts_));
}

const LoopSummary& LoopEvaluator::evaluate(const control::Controller& C) {
  check_ts(C.sample_time());
  if (loop_.domain == Domain::continuous) {
    if (C.delay_samples() != 0)
      throw std::invalid_argument(fmt::format(
          "analysis.domain continuous: the controller's {} sample(s) of delay have no rational continuous "
          "equivalent; use the discrete domain",
          C.delay_samples()));
  }
  // C(z) = gain prod b_i(z) / prod a_i(z) z^-d, multiplied in the order of
  // Controller::transfer_function().
  std::array<double, kCap> tmp{};
  std::size_t nn = 1, nd = 1;
  c_num_[0] = C.gain();
  c_den_[0] = 1.0;
  for (const auto& s : C.sections()) {
    const auto k = static_cast<std::size_t>(s.order) + 1;
    if (nd + k - 1 > kCap)
      throw std::invalid_argument(
          fmt::format("controller: degree above the loop evaluator's {}", kMaxOrder));
    lti::poly_mul_to(PolyView(c_num_.data(), nn), PolyView(s.b.data(), k), std::span<double>(tmp.data(), nn + k - 1));
    nn += k - 1;
    std::copy_n(tmp.begin(), nn, c_num_.begin());
    lti::poly_mul_to(PolyView(c_den_.data(), nd), PolyView(s.a.data(), k), std::span<double>(tmp.data(), nd + k - 1));
    nd += k - 1;
    std::copy_n(tmp.begin(), nd, c_den_.begin());
  }
  if (nd + static_cast<std::size_t>(C.delay_samples()) > kCap)
    throw std::invalid_argument(fmt::format("controller: degree above the loop evaluator's {}", kMaxOrder));
  for (int i = 0; i < C.delay_samples(); ++i) c_den_[nd++] = 0.0;  // z^-d
  return evaluate(PolyView(c_num_.data(), nn), PolyView(c_den_.data(), nd), C.structure());
}

const LoopSummary& LoopEvaluator::evaluate(PolyView c_num, PolyView c_den, control::Structure structure) {
  feedback_ = structure == control::Structure::feedback;
  form_loop(c_num, c_den);
  LoopSummary& s = sum_;
  s = LoopSummary{};
  s.feedback = feedback_;
  closed_loop_poles(s);
  if (loop_.domain == Domain::discrete) margins_discrete(s);
  else margins_continuous(s);
  step_and_move(s);
  return s;
}

// Stage 1: C (its continuous analogue in the s domain), L = C G and the characteristic 1 + L.
void LoopEvaluator::form_loop(PolyView c_num, PolyView c_den) {
  const bool discrete = loop_.domain == Domain::discrete;
  if (!discrete && loop_.plant_delay_samples != 0)
    throw std::invalid_argument("analysis.delay_samples: a sample delay needs the discrete domain");
  RationalView(c_num, c_den, Domain::discrete, Ts_, 1.0).validate("controller C(z)");
  nc_num_ = store(lti::poly_trim_view(c_num, 0.0), c_num_.data(), kCap, "controller C(z)");
  nc_den_ = store(lti::poly_trim_view(c_den, 0.0), c_den_.data(), kCap, "controller C(z)");
  PolyView cn(c_num_.data(), nc_num_), cd(c_den_.data(), nc_den_);
  if (!discrete) {
    // The continuous analogue of the digital controller (Table 4.2 analyses s-domain ones).
    lti::Rational cz;
    cz.num.assign(cn.begin(), cn.end());
    cz.den.assign(cd.begin(), cd.end());
    cz.Ts = Ts_;
    c_cont_ = lti::d2c_tustin(cz, plant_.w0);
    cn = c_cont_.num;
    cd = c_cont_.den;
  }
  const RationalView C = controller();
  C.validate("controller C(z)");
  const PolyView gn = lti::poly_trim_view(plant_.num, 0.0), gd = lti::poly_trim_view(plant_.den, 0.0);
  if (cd.size() + gd.size() - 1 > kCap || cn.size() + gn.size() - 1 > kCap)
    throw std::invalid_argument(fmt::format("loop L = C G: degree {} exceeds the loop evaluator's {} (plant G of degree {}, "
                                            "controller C of degree {}; each sample of delay adds one to C or G)",
                                            cd.size() + gd.size() - 2, kMaxOrder, gd.size() - 1, cd.size() - 1));
  nl_num_ = cn.size() + gn.size() - 1;
  nl_den_ = cd.size() + gd.size() - 1;
  lti::poly_mul_to(cn, gn, std::span<double>(l_num_.data(), nl_num_));
  lti::poly_mul_to(cd, gd, std::span<double>(l_den_.data(), nl_den_));
  const RationalView L = loop();
  L.validate("loop L = C G");
  // 1 + L = (D + N)/D, aligned at the constant term (lti::closed_loop).
  n_ch_ = std::max(nl_num_, nl_den_);
  std::fill_n(ch_.begin(), n_ch_, 0.0);
  for (std::size_t i = 0; i < nl_den_; ++i) ch_[n_ch_ - nl_den_ + i] += l_den_[i];
  for (std::size_t i = 0; i < nl_num_; ++i) ch_[n_ch_ - nl_num_ + i] += l_num_[i];
}

// Stage 2: the closed-loop poles; stability from them, the dominant one decays slowest.
void LoopEvaluator::closed_loop_poles(LoopSummary& s) {
  const bool discrete = loop_.domain == Domain::discrete;
  const RationalView T = closed();
  // Closed-loop poles; stability from them, the dominant one decays slowest (largest Re s).
  // Only the largest ones need the double-double polish: they set the radius and hold the
  // dominant pole (Re s = ln|z| / Ts is largest there, and a conjugate has the same |z|).
  n_poles_ = discrete ? lti::poly_roots_z_to(T.den, roots_, false) : lti::poly_roots_to(T.den, roots_);
  if (discrete) {
    double rmax = 0.0;
    for (std::size_t i = 0; i < n_poles_; ++i) rmax = std::max(rmax, std::abs(roots_[i]));
    const std::span<Complex> z(roots_.data(), n_poles_);
    for (std::size_t i = 0; i < n_poles_; ++i)
      if (std::abs(roots_[i]) >= (1.0 - 1e-6) * rmax) lti::poly_polish_root_z(T.den, z, i);
  }
  for (std::size_t i = 0; i < n_poles_; ++i) poles_[i] = describe_root(T, roots_[i]);
  std::sort(poles_.begin(), poles_.begin() + static_cast<long>(n_poles_), root_order);
  double radius = 0.0, real = -HUGE_VAL, slowest = -HUGE_VAL;
  for (std::size_t i = 0; i < n_poles_; ++i) {
    const Root& p = poles_[i];
    radius = std::max(radius, std::abs(p.v));
    real = std::max(real, p.s.real());
    if (p.v.imag() >= 0.0 && p.s.real() > slowest) {
      slowest = p.s.real();
      s.dominant = p;
      s.has_dominant = true;
    }
  }
  if (discrete) {
    s.max_pole_radius = radius;
    s.stable = radius < 1.0;
  } else {
    s.max_pole_real = real;
    s.stable = real < 0.0;
  }
}

// Stage 3 in the s domain: margins, bandwidth, Ms and the disk margin from the roots.
void LoopEvaluator::margins_continuous(LoopSummary& s) {
  const RationalView L = loop(), T = closed();
  const lti::NearestMargins m = lti::nearest_margins(L);
  s.gm = m.gm;
  s.pm = m.pm;
  s.dm = m.dm;
  if (s.stable) {
    s.bandwidth_hz = lti::bandwidth(T) / (2.0 * M_PI);
    if (s.feedback) s.sensitivity_peak = lti::peak_gain(sensitivity());
  }
  s.disk_margin = s.feedback && !s.stable ? lti::disk_of(0.0, report_.disk_skew) : lti::disk_margin(L, report_.disk_skew);
}

// Stage 3 in the z domain: margins, bandwidth, Ms and the disk margin on one feature grid.
void LoopEvaluator::margins_discrete(LoopSummary& s) {
  const RationalView L = loop(), T = closed(), C = controller();
  const PolyView cn = C.num, cd = C.den;
  // Margins, bandwidth and Ms on one grid refined around the poles and zeros, in the w-plane,
  // of L, T and S: the closed-loop poles just found, the open-loop poles (the plant's, cached,
  // and C(z)'s) and the open-loop zeros (likewise). Each function's own poles and zeros are
  // among them (lti::FeatureGrid).
  std::array<Complex, 5 * kCap> f{};
  std::size_t nf = 0;
  auto add_w = [&](Complex z) {
    if (nf < f.size()) f[nf++] = (z - 1.0) / (z + 1.0);  // z = -1 maps to infinity: ignored
  };
  std::array<Complex, kCap> cr{};
  for (std::size_t i = 0; i < n_poles_; ++i) add_w(roots_[i]);
  for (const Complex& z : plant_poles_z_) add_w(z);
  const std::size_t ncp = lti::poly_roots_z_to(cd, cr, false);
  for (std::size_t i = 0; i < ncp; ++i) add_w(cr[i]);
  for (const Complex& z : plant_zeros_z_) add_w(z);
  const std::size_t ncz = lti::poly_roots_z_to(cn, cr, false);
  for (std::size_t i = 0; i < ncz; ++i) add_w(cr[i]);
  const lti::FeatureGrid grid(std::span<const Complex>(f.data(), nf));
  // L = N/D in the w-plane once; T = N/(N+D) and S = D/(N+D) have the same size and map linearly.
  const lti::CurvePolys pl(L);
  const lti::NearestMargins m = lti::nearest_margins_grid(L, grid, &pl);
  s.gm = m.gm;
  s.pm = m.pm;
  s.dm = m.dm;
  // The grid holds the closed-loop poles of a feedback loop only; a feed-forward C G's disk
  // margin (of C G under unity feedback, as its margins) takes the root-based route.
  s.disk_margin = s.feedback ? lti::disk_of(0.0, report_.disk_skew) : lti::disk_margin(L, report_.disk_skew);
  if (s.stable) {
    std::array<double, kCap> nd{};
    const std::size_t n = pl.N.size();
    for (std::size_t i = 0; i < n; ++i) nd[i] = pl.N[i] + pl.D[i];
    const PolyView sum(nd.data(), n);
    if (s.feedback) {
      const lti::CurvePolys pt(pl.N.span(), sum), ps(pl.D.span(), sum);
      s.bandwidth_hz = lti::bandwidth_grid(T, grid, 3.0, &pt) / (2.0 * M_PI);
      s.sensitivity_peak = lti::peak_gain_grid(sensitivity(), grid, &ps);
      s.disk_margin = lti::disk_margin_grid(L, grid, report_.disk_skew, &pl);
    } else {
      s.bandwidth_hz = lti::bandwidth_grid(T, grid, 3.0, &pl) / (2.0 * M_PI);  // T = L
    }
  }
}

// Stage 4: the unit step of T, then the reference move (a step move is the same curve, scaled).
void LoopEvaluator::step_and_move(LoopSummary& s) {
  const bool discrete = loop_.domain == Domain::discrete;
  const RationalView T = closed();
  s.final_value = T.dc_gain();
  const double band = band_;
  if (!discrete) {
    StepResult st = step_response(lti::to_rational(T), report_.step_duration, band);
    cont_t_ = std::move(st.t);
    cont_y_ = std::move(st.y);
    s.step_bounded = st.bounded && s.stable;
    if (s.step_bounded) s.step = st.m;
    return;
  }
  const double limit = blow_up_limit(s.final_value);
  const std::size_t k = lti::filter(T, ones_, step_y_, limit);
  step_count_ = k;
  s.step_bounded = k == n_step_ && s.stable;  // a slowly growing response is not a step response
  if (s.step_bounded && step_has_metrics(true, s.final_value, n_step_))
    s.step = step_metrics(step_t_.data(), step_y_.data(), n_step_, s.final_value, band);
  s.has_move = has_move_;
  if (has_move_) {
    const double span = move_.x_end - move_.x_start, base = s.final_value * move_.x_start;
    std::size_t km = k;
    if (move_is_step_) std::copy_n(step_y_.begin(), k, move_y_.begin());
    else km = lti::filter(T, move_r_, move_y_, limit);
    n_move_ = km;
    for (std::size_t i = 0; i < km; ++i) move_y_[i] = base + span * move_y_[i];
    s.move_bounded = km == n_step_ && s.stable;
    if (s.move_bounded) {
      metrics::CurveView cv;
      cv.t = move_t_.data();
      cv.y = move_y_.data();
      cv.n = km;
      s.move = metrics::evaluate(cv, move_.t_start, move_t_[km - 1], move_.x_start, move_.x_end,
                                 metrics::Options{band}, hcb_);
    }
  }
}

std::span<const double> LoopEvaluator::move_u() {
  if (!has_move_ || !sum_.move_bounded || !sum_.feedback || loop_.domain != Domain::discrete) return {};
  const double span = move_.x_end - move_.x_start, base = sum_.final_value * move_.x_start;
  move_e_.resize(n_move_);
  move_u_.resize(n_move_);
  for (std::size_t i = 0; i < n_move_; ++i) move_e_[i] = move_r_[i] - (move_y_[i] - base) / span;
  const std::size_t k = lti::filter(controller(), move_e_, move_u_);
  const double g = plant_.dc_gain();
  const double u0 = std::isfinite(g) && g != 0.0 ? move_.x_start / g : move_.x_start;
  for (std::size_t i = 0; i < k; ++i) move_u_[i] = u0 + span * move_u_[i];
  return {move_u_.data(), k};
}

RationalView LoopEvaluator::controller() const {
  if (loop_.domain == Domain::continuous) return RationalView(c_cont_);
  return RationalView(PolyView(c_num_.data(), nc_num_), PolyView(c_den_.data(), nc_den_), Domain::discrete, Ts_, 1.0);
}

RationalView LoopEvaluator::loop() const {
  return RationalView(PolyView(l_num_.data(), nl_num_), PolyView(l_den_.data(), nl_den_), plant_.domain, plant_.Ts,
                      plant_.w0);
}

RationalView LoopEvaluator::closed() const {
  RationalView r = loop();
  if (feedback_) r.den = PolyView(ch_.data(), n_ch_);
  return r;
}

RationalView LoopEvaluator::sensitivity() const {
  RationalView r = loop();
  r.num = PolyView(l_den_.data(), nl_den_);
  r.den = PolyView(ch_.data(), n_ch_);
  return r;
}

std::span<const double> LoopEvaluator::step_t() const {
  if (loop_.domain == Domain::continuous) return cont_t_;
  return {step_t_.data(), step_count_};
}

std::span<const double> LoopEvaluator::step_y() const {
  if (loop_.domain == Domain::continuous) return cont_y_;
  return {step_y_.data(), step_count_};
}

}  // namespace piezo::analysis
