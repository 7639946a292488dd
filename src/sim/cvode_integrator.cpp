// CVODE (SUNDIALS 6.4) integrator: BDF, dense linear solver, analytic Jacobian. Bounded by
// CVodeSetStopTime at every event (cf. cvDisc_dns.c) and restarted with CVodeReInit where the
// integrated remainder's right-hand side has a kink (docs/model.md, "CVODE formulation").
#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdlib>
#include <memory>
#include <string>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <fmt/format.h>

#include "lti/discretize.hpp"
#include "solvers/cvode.hpp"
#include "sim/hold_cache.hpp"
#include "sim/integrator.hpp"

namespace piezo::sim {
namespace {

using solvers::cvode_flag_name;

/// e^{lambda s} and (e^{lambda s} - 1)/lambda (given 1/lambda; s for lambda = 0), the second
/// without the cancellation of e^z - 1 at small |z|: one exp, expm1 and sincos.
void modal_factors(std::complex<double> lambda, std::complex<double> inv_lambda, double s,
                   std::complex<double>& e, std::complex<double>& g) {
  const double x = lambda.real() * s, y = lambda.imag() * s;
  if (y == 0.0) {
    e = std::exp(x);
    g = lambda.real() == 0.0 ? s : std::expm1(x) * inv_lambda.real();
    return;
  }
  const double ex = std::exp(x), sy = std::sin(y), cy = std::cos(y);
  const double one_minus_cos = cy > 0.0 ? sy * sy / (1.0 + cy) : 1.0 - cy;
  e = std::complex<double>(ex * cy, ex * sy);
  g = std::complex<double>(std::expm1(x) * cy - one_minus_cos, ex * sy) * inv_lambda;
}

/// The closed-form anchor of the remainder formulation: over an interval from t0 with the input
/// u0 = u(t0) held, phi(t) is the exact ZOH solution of the whole linear description
/// (plant::describe), phi' = A phi + B u0 from phi(t0):
///   phi(t0 + s) = e^{A s} phi(t0) + int_0^s e^{A r} dr B u0.
/// At output and stop times (offsets on the output grid) it uses the exact path's cached
/// propagators (HoldCache); at CVODE's internal times (root functions, a limited right-hand side)
/// the modal form of the same solution, from the eigen-decomposition of the scaled active block
/// of A. Unusable when that block is not diagonalisable with a well-conditioned eigenbasis
/// (e.g. amplifier pole = 1/(R C)); CVODE then integrates y itself.
class Anchor {
 public:
  Anchor(const piezo::plant::Description& d, const State& scale) : A_(d.A), B_(d.B), cache_(d.A, d.B, false) {
    for (int i = 0; i < kStates; ++i)
      if (d.active[i]) act_[n_++] = i;
    if (n_ == 0) return;
    // Scaled to each state's full scale: SI entries span 1 to 1e8, the eigenbasis is far better
    // conditioned on the scaled block.
    CMat As(n_, n_);
    for (int r = 0; r < n_; ++r)
      for (int c = 0; c < n_; ++c) As(r, c) = d.A(act_[r], act_[c]) * scale[act_[c]] / scale[act_[r]];
    Eigen::ComplexEigenSolver<CMat> es(As);
    if (es.info() != Eigen::Success) return;
    const CMat V = es.eigenvectors();
    const Eigen::FullPivLU<CMat> lu(V);
    if (!lu.isInvertible() || lu.rcond() < 1e-8) return;
    const CMat Vi = lu.inverse();
    lam_ = es.eigenvalues();
    inv_lam_.resize(n_);
    for (int k = 0; k < n_; ++k) inv_lam_[k] = lam_[k] == 0.0 ? 0.0 : 1.0 / lam_[k];
    vs_.resize(n_, n_);  // modal -> unscaled active states
    vis_.resize(n_, n_);  // unscaled active states -> modal
    wb_.resize(n_, kInputs);
    for (int r = 0; r < n_; ++r)
      for (int c = 0; c < n_; ++c) {
        vs_(r, c) = V(r, c) * scale[act_[r]];
        vis_(r, c) = Vi(r, c) / scale[act_[c]];
      }
    for (int r = 0; r < n_; ++r)
      for (int k = 0; k < kInputs; ++k) {
        std::complex<double> s = 0.0;
        for (int c = 0; c < n_; ++c) s += vis_(r, c) * d.B(act_[c], k);
        wb_(r, k) = s;
      }
    // Check the modal form against the Van Loan propagators over one 20 us interval.
    usable_ = true;
    const double h = 20e-6;
    const lti::HoldIntegrals z = lti::hold_integrals(d.A, d.B, h, false);
    for (int j = 0; j < kStates + kInputs && usable_; ++j) {
      State y0 = State::Zero();
      InputVector u = InputVector::Zero();
      if (j < kStates) y0[j] = scale[j];
      else u[j - kStates] = 1.0;
      set(0.0, y0, u);
      State p;
      modal(h, p);
      const State ref = z.phi * y0 + z.gamma * u;
      for (int i = 0; i < kStates; ++i)
        if (!(std::fabs(p[i] - ref[i]) <= 1e-9 * scale[i])) usable_ = false;
    }
  }
  bool usable() const { return usable_; }

  /// New anchor at t0: phi(t0) = phi0 with the held input u0.
  void set(double t0, const State& phi0, const InputVector& u0) {
    t0_ = t0;
    memo_s_ = NAN;
    phi0_ = phi0;
    u0_ = u0;
    bu0_.noalias() = B_ * u0;
    a_.resize(n_);
    b_.resize(n_);
    for (int r = 0; r < n_; ++r) {
      std::complex<double> sa = 0.0, sb = 0.0;
      for (int c = 0; c < n_; ++c) sa += vis_(r, c) * phi0[act_[c]];
      for (int k = 0; k < kInputs; ++k) sb += wb_(r, k) * u0[k];
      a_[r] = sa;
      b_[r] = sb;
    }
  }
  const InputVector& u0() const { return u0_; }

  /// phi(t) at an output or stop time: the exact path's propagator for the offset, computed once
  /// per distinct offset.
  void at_output(double t, State& phi) {
    const double s = t - t0_;
    if (s == 0.0) {
      phi = phi0_;
    } else if (s == memo_s_) {
      phi = memo_;
    } else {
      const HoldCache::Entry& e = cache_.get(s);
      phi.noalias() = e.phi * phi0_ + e.gam * u0_;
    }
  }
  /// phi(t) at any time: a cached propagator if the offset has one, else the modal form. The
  /// last propagated value is kept (an output's root check and its row ask for the same time).
  void at(double t, State& phi) const {
    const double s = t - t0_;
    if (s == 0.0) {
      phi = phi0_;
    } else if (s == memo_s_) {
      phi = memo_;
    } else if (const HoldCache::Entry* e = cache_.find(s)) {
      phi.noalias() = e->phi * phi0_ + e->gam * u0_;
      memo_s_ = s;
      memo_ = phi;
    } else {
      modal(s, phi);
    }
  }
  /// phi' = A phi + B u0.
  void slope(const State& phi, State& dphi) const { dphi.noalias() = A_ * phi + bu0_; }

 private:
  using CMat = Eigen::Matrix<std::complex<double>, Eigen::Dynamic, Eigen::Dynamic, 0, kStates, kStates>;
  using CVec = Eigen::Matrix<std::complex<double>, Eigen::Dynamic, 1, 0, kStates, 1>;
  using CIn = Eigen::Matrix<std::complex<double>, Eigen::Dynamic, kInputs, 0, kStates, kInputs>;

  void modal(double s, State& phi) const {
    std::array<std::complex<double>, kStates> c{};
    for (int k = 0; k < n_; ++k) {
      std::complex<double> e, g;
      modal_factors(lam_[k], inv_lam_[k], s, e, g);
      c[k] = e * a_[k] + g * b_[k];
    }
    phi = phi0_ + s * bu0_;  // inactive states: zero rows of A
    for (int r = 0; r < n_; ++r) {
      std::complex<double> v = 0.0;
      for (int k = 0; k < n_; ++k) v += vs_(r, k) * c[k];
      phi[act_[r]] = v.real();
    }
  }

  StateMatrix A_;
  InputMatrix B_;
  HoldCache cache_;
  std::array<int, kStates> act_{};
  int n_ = 0;
  bool usable_ = false;
  CVec lam_, inv_lam_, a_, b_;
  CMat vs_, vis_;
  CIn wb_;
  double t0_ = 0.0;
  State phi0_ = State::Zero(), bu0_ = State::Zero();
  mutable double memo_s_ = NAN;  ///< offset of the last propagated value
  mutable State memo_ = State::Zero();
  InputVector u0_ = InputVector::Zero();
};

/// CVODE's vectors hold the first `n` states: the output-inductance current (the last state) only
/// when it is active. An inactive state in them would count in CVODE's WRMS norms (divided by
/// the length) and change its step choices on every scenario without an inductor.
State load(const double* p, int n) {
  State y = State::Zero();
  for (int i = 0; i < n; ++i) y[i] = p[i];
  return y;
}
void store(const State& y, double* p, int n) {
  for (int i = 0; i < n; ++i) p[i] = y[i];
}

struct UserData {
  const Plant* plant = nullptr;
  int n = kStates;               ///< length of CVODE's vectors (see load)
  Held held;
  AmpMode mode = AmpMode::free;  ///< fixed between two limit crossings (root functions)
  Anchor* anchor = nullptr;      ///< set while CVODE integrates the remainder w = y - phi
  bool linear = false;           ///< the right-hand side is the linear description alone (Plant::linear)
  HystState hs;                  ///< MRC element modes and slips, fixed between two root crossings
  /// The plant state y = w + phi(t) for CVODE's state w.
  State state(double t, const double* w) const {
    State y = load(w, n);
    if (anchor) {
      State phi;
      anchor->at(t, phi);
      y += phi;
    }
    return y;
  }
};

int rhs(sunrealtype t, N_Vector wv, N_Vector wdot, void* ud) {
  auto* d = static_cast<UserData*>(ud);
  const State w = load(N_VGetArrayPointer(wv), d->n);
  State dw;
  const auto& desc = d->plant->description();
  if (d->anchor && d->linear) {
    // f(w + phi) - phi' with f = A y + B u(t): w' = A w + B (u(t) - u0), zero for held inputs.
    dw.noalias() = desc.A * w + desc.B * (d->plant->input(t, d->held) - d->anchor->u0());
  } else if (d->anchor) {
    State phi, dphi, dy;
    d->anchor->at(t, phi);
    d->plant->derivatives(t, w + phi, d->held, d->mode, dy);
    d->anchor->slope(phi, dphi);
    dw = dy - dphi;  // w' = y' - phi'
  } else {
    State dy;
    d->plant->derivatives(t, w, d->held, d->mode, dy);
    dw = dy;
  }
  store(dw, N_VGetArrayPointer(wdot), d->n);
  return std::isfinite(dw.sum()) ? 0 : 1;  // recoverable failure on NaN/Inf
}

int jac(sunrealtype t, N_Vector w, N_Vector, SUNMatrix J, void* ud, N_Vector, N_Vector, N_Vector) {
  auto* d = static_cast<UserData*>(ud);
  StateMatrix Jm;
  if (d->linear) {
    Jm = d->plant->description().A;
  } else {
    // dw'/dw = dy'/dy: phi does not depend on w.
    d->plant->jacobian(t, d->state(t, N_VGetArrayPointer(w)), d->held, d->mode, Jm);
  }
  // SUNDIALS dense matrices are column-major, like Eigen's default.
  Eigen::Map<Eigen::MatrixXd>(SUNDenseMatrix_Data(J), d->n, d->n) = Jm.topLeftCorner(d->n, d->n);
  return 0;
}

// The amplifier's current limits (g[0], g[1]), the MRC elements' stick/slip changes (g[2..]) and
// the two-slope spring's side (g[2 + elements], x = 0) as root functions of y = w + phi: the
// modes switch exactly at the crossing.
void root_functions(const UserData& d, double t, const State& y, double* g) {
  d.plant->limit_roots(t, y, d.held, d.mode, g);
  d.plant->element_roots(t, y, d.held, d.mode, d.hs, g + 2);
  if (d.plant->has_asymmetry()) g[2 + d.plant->elements()] = d.plant->spring_root(y, d.held.compressed);
}

int roots(sunrealtype t, N_Vector w, sunrealtype* g, void* ud) {
  auto* d = static_cast<UserData*>(ud);
  root_functions(*d, t, d->state(t, N_VGetArrayPointer(w)), g);
  return 0;
}

constexpr int kMaxRoots = 2 + kMaxElements + 1;
using Roots = std::array<double, kMaxRoots>;

class Cvode final : public Integrator {
 public:
  Cvode(const Plant& plant, const SimOptions& opt) : anchor_(plant.description(), plant.scale()) {
    data_.plant = &plant;
    n_ = data_.n = plant.description().active[piezo::plant::kIout] ? kStates : kStates - 1;
    solvers::CvodeSetup setup;
    setup.n = n_;
    setup.rhs = rhs;
    setup.jac = jac;
    setup.user_data = &data_;
    setup.rtol = opt.rtol;
    const State sc = plant.scale();
    for (int i = 0; i < n_; ++i) setup.atol.push_back(opt.atol * sc[i]);
    setup.max_steps = opt.max_steps;
    setup.max_step = opt.max_step;
    setup.max_order = opt.max_order;
    data_.hs = plant.initial_hysteresis();
    nr_ = 2 + plant.elements() + (plant.has_asymmetry() ? 1 : 0);
    roots_ = plant.has_current_limit() || plant.has_hysteresis() || plant.has_asymmetry();
    if (roots_) setup.roots = nr_, setup.root_fn = roots;
    setup.initial_step = opt.initial_step;
    setup.fused_ops = true;  // fused linear combinations in the Nordsieck updates
    cv_ = std::make_unique<solvers::CvodeSolver>(setup);
    mem_ = cv_->mem();
    y_ = cv_->y();
    tmp_ = cv_->scratch();
    max_steps_ = opt.max_steps;
    init_step_ = opt.initial_step;
  }

  void reset(double t, const State& y_in, const Held& h, double t_stop, Jump jump) override {
    const Plant& plant = *data_.plant;
    if (pending_) apply_root();  // a corner at the end of the last interval
    data_.held = h;
    data_.held.hyst = plant.has_hysteresis() ? &data_.hs : nullptr;
    // The spring's side from the state (a restart where it changed; the root at x = 0 sets it
    // between two resets).
    const bool was_compressed = compressed_;
    compressed_ = data_.held.compressed = plant.compressed(y_in);
    // The anchor needs a held V (the digital loop, a held drive sample), not a ramp or an
    // interpolated drive.
    const bool anchored = anchor_.usable() && !h.drive && h.v_slope == 0.0;
    const AmpMode mode = plant.mode_of(t, y_in, data_.held);
    // A mode change found here (not at a root): with an output inductance the current is put on
    // the limit.
    State y = y_in;
    if (started_) plant.project(t, y, data_.held, data_.mode, mode);
    // The element modes after a jump of the input (an element whose charge turned back sticks).
    const bool slipped = plant.settle_elements(t, y, data_.held, mode, data_.hs);
    slip_changes_ += slipped ? 1 : 0;
    const bool linear = anchored && plant.linear(data_.held, mode);
    bool restart = !started_ || jump == Jump::other || slipped || compressed_ != was_compressed || anchored != (data_.anchor != nullptr) || mode != data_.mode ||
                   std::fabs(t - tn_) > 1e-12 * std::max(std::fabs(t), 1e-6);  // CVODE is not at t
    // A new held target: phi is re-anchored at t and stays continuous. While the right-hand side
    // is the linear description alone, the remainder's is w' = A w + B (u - u0) on both sides of
    // t, smooth, and CVODE keeps its history. Otherwise (a limit, a branch, isolated, or no
    // anchor) the kink of the input reaches the remainder (phi'' jumps); carrying the BDF history
    // across it was measured to fool the error estimate, so CVODE restarts there.
    // H(q) alone (amplifier free, no branch, not isolated, no mode change here): the remainder
    // carries only the smooth hysteresis voltage, and CVODE keeps its history.
    const bool smooth = anchored && plant.has_hysteresis() && !slipped && plant.linear_but_hysteresis(data_.held, mode);
    if (jump == Jump::target && !linear && !smooth) restart = true;
    if (anchored) {
      State phi0 = y;
      InputVector u0 = plant.input(t, h);
      if (!restart) {
        phi0 -= load(N_VGetArrayPointer(y_), n_);  // phi(t) = y - w(t): continuous
        // Only the held V may jump here; the force and base inputs keep their anchor values, so
        // B (u(t) - u0) in w' stays continuous (a base vibration or force ramp is carried by w).
        const double v = u0[piezo::plant::kInV];
        u0 = anchor_.u0();
        u0[piezo::plant::kInV] = v;
      }
      anchor_.set(t, phi0, u0);
    }
    data_.anchor = anchored ? &anchor_ : nullptr;
    data_.mode = mode;
    data_.linear = linear;
    if (restart) {
      store(anchored ? State::Zero() : y, N_VGetArrayPointer(y_), n_);
      reinit(t, y_);
      // Start with the configured step, else the step the last interval ended with: saves the
      // ramp-up after each restart.
      const double h0 = init_step_ > 0.0 ? init_step_ : h_last_;
      if (h0 > 0.0) check(CVodeSetInitStep(mem_, std::min(h0, t_stop - t)), "CVodeSetInitStep");
    } else {
      mark(t, load(N_VGetArrayPointer(y_), n_));  // the held input may have changed
    }
    t_stop_ = t_stop;
    check(CVodeSetStopTime(mem_, t_stop), "CVodeSetStopTime");
  }

  void advance(double t_out, State& y) override {
    // One CVODE step at a time (CV_ONE_STEP): the outputs are read from the step's interpolant
    // (CVodeGetDky). CVODE checks the root functions at every step end; check_output() checks
    // them at every output time too, as CVODE does in CV_NORMAL mode.
    long steps = 0;
    for (;;) {
      if (pending_ && t_out > root_t_) {
        apply_root();
        continue;
      }
      if (pending_) {  // CVODE's corner at root_t_ >= t_out: nothing crosses before it
        if (t_out >= root_t_) {
          y = root_w_;
        } else {
          interpolate(t_out);
          y = w_out_;
        }
        break;
      }
      if (t_out == tn_) {
        y = load(N_VGetArrayPointer(y_), n_);
        break;
      }
      if (t_out < tn_) {
        if (check_output(t_out)) continue;  // a corner before t_out: apply it and go on from there
        y = w_out_;
        break;
      }
      if (++steps > max_steps_)
        throw std::runtime_error(
            fmt::format("CVODE failed at t = {:.9g} s ({})", tn_, cvode_flag_name(CV_TOO_MUCH_WORK)));
      step();
    }
    if (data_.anchor) {
      State phi;
      anchor_.at_output(t_out, phi);
      y += phi;
    }
  }

  IntegratorStats stats() const override {
    IntegratorStats s = total_;
    counters(s);
    s.restarts = restarts_;
    s.limit_corners = corners_;
    s.slip_changes = slip_changes_;
    s.spring_changes = spring_changes_;
    return s;
  }
  const HystState* hysteresis() const override { return data_.plant->has_hysteresis() ? &data_.hs : nullptr; }
  void set_hysteresis(const HystState& hs) override { data_.hs = hs; }

 private:
  /// Adds CVODE's counters since the last CVodeReInit (which zeroes them) to s.
  void counters(IntegratorStats& s) const {
    const solvers::CvodeCounters c = cv_->counters();
    s.steps += c.steps, s.rhs_evals += c.rhs_evals, s.jac_evals += c.jac_evals;
    s.error_test_fails += c.error_test_fails, s.lin_setups += c.lin_setups;
  }
  /// CVodeReInit at t from CVODE's state w, the counters folded into the totals first.
  void reinit(double t, N_Vector w) {
    if (started_) counters(total_);
    check(CVodeReInit(mem_, t, w), "CVodeReInit");
    ++restarts_;
    started_ = true;
    tn_ = t;
    pending_ = false;
    mark(t, load(N_VGetArrayPointer(w), n_));
  }
  /// Root functions at t for CVODE's state w.
  Roots root_values(double t, const State& w) const {
    Roots g{};
    root_functions(data_, t, data_.state(t, w.data()), g.data());
    return g;
  }
  bool any_crossed(const Roots& a, const Roots& b) const {
    for (int i = 0; i < nr_; ++i)
      if (crossed(a[i], b[i])) return true;
    return false;
  }
  /// A new start of the root checks at CVODE's current time t (after a restart or a reset).
  void mark(double t, const State& w) {
    if (!roots_) return;
    chk_t_ = t;
    chk_g_ = end_g_ = root_values(t, w);
  }
  static bool crossed(double lo, double hi) { return (lo < 0.0 && hi >= 0.0) || (lo > 0.0 && hi <= 0.0); }
  /// One internal step towards the stop time; a root found in it is kept pending until the
  /// outputs before it are read.
  void step() {
    sunrealtype tret = tn_;
    const double t_start = tn_;
    const int flag = CVode(mem_, t_stop_, y_, &tret, CV_ONE_STEP);
    if (flag < 0)
      throw std::runtime_error(fmt::format("CVODE failed at t = {:.9g} s ({})", tret, cvode_flag_name(flag)));
    if (flag == CV_ROOT_RETURN) {
      CVodeGetRootInfo(mem_, root_info_);
      root_t_ = tret;
      root_w_ = load(N_VGetArrayPointer(y_), n_);
      pending_ = true;
      return;
    }
    tn_ = tret;
    sunrealtype h = 0;
    CVodeGetLastStep(mem_, &h);
    if (h > 0) h_last_ = h;
    // CVODE found no sign change over the step: the outputs inside it are checked from its start.
    if (roots_) {
      chk_t_ = t_start;
      chk_g_ = end_g_;
      end_g_ = root_values(tn_, load(N_VGetArrayPointer(y_), n_));
    }
  }
  /// w at t inside the last step, from CVODE's interpolant (into w_out_).
  void interpolate(double t) {
    check(CVodeGetDky(mem_, t, 0, tmp_), "CVodeGetDky");
    w_out_ = load(N_VGetArrayPointer(tmp_), n_);
  }
  /// Interpolates w at the output time t_out inside the last step and checks the root functions
  /// there against the last check. On a sign change the corner is located by bisection on the
  /// step's interpolant and kept pending; returns true then.
  bool check_output(double t_out) {
    interpolate(t_out);
    if (!roots_ || t_out <= chk_t_) return false;
    const Roots g = root_values(t_out, w_out_);
    if (!any_crossed(chk_g_, g)) {
      chk_t_ = t_out;
      chk_g_ = g;
      return false;
    }
    double lo = chk_t_, hi = t_out;
    Roots g_hi = g;
    State w_hi = w_out_;
    const double tol = 1e-13 * (std::fabs(hi) + (hi - lo));
    while (hi - lo > tol) {
      const double mid = 0.5 * (lo + hi);
      check(CVodeGetDky(mem_, mid, 0, tmp_), "CVodeGetDky");
      const State w = load(N_VGetArrayPointer(tmp_), n_);
      const Roots gm = root_values(mid, w);
      if (any_crossed(chk_g_, gm)) {
        hi = mid;
        g_hi = gm;
        w_hi = w;
      } else {
        lo = mid;
      }
    }
    for (int i = 0; i < nr_; ++i) root_info_[i] = crossed(chk_g_[i], g_hi[i]) ? (g_hi[i] > chk_g_[i] ? 1 : -1) : 0;
    root_t_ = hi;
    root_w_ = w_hi;
    pending_ = true;
    return true;
  }
  /// A limit corner at the pending root: switch the mode there and restart from the corner (the
  /// anchor stays: y = w + phi is continuous and w carries the limited part).
  void apply_root() {
    AmpMode& m = data_.mode;
    const AmpMode from = m;
    if (root_info_[0] > 0) m = AmpMode::source;
    else if (root_info_[0] < 0 && m == AmpMode::source) m = AmpMode::free;
    if (root_info_[1] < 0) m = AmpMode::sink;
    else if (root_info_[1] > 0 && m == AmpMode::sink) m = AmpMode::free;
    // The spring's side: x falling through 0 compresses it, rising through 0 elongates it.
    if (const int dir = data_.plant->has_asymmetry() ? root_info_[2 + data_.plant->elements()] : 0; dir != 0) {
      compressed_ = data_.held.compressed = dir < 0;
      ++spring_changes_;
    }
    data_.linear = data_.anchor && data_.plant->linear(data_.held, m);
    const double t = root_t_;
    // With an output inductance the current state is put on the limit (w carries the change).
    const State y = data_.state(t, root_w_.data());
    if (root_info_[0] != 0 || root_info_[1] != 0) ++corners_;
    // An element changes mode where its root function falls through zero while it sticks (the
    // break-away), or where dq/dt turns against its slip.
    for (int i = 0; i < data_.hs.n; ++i) {
      const int dir = root_info_[2 + i];
      const Slip sm = data_.hs.mode[static_cast<std::size_t>(i)];
      if ((sm == Slip::stick && dir < 0) || (sm == Slip::up && dir < 0) || (sm == Slip::down && dir > 0)) {
        data_.plant->switch_element(i, y, data_.hs);
        ++slip_changes_;
      }
    }
    State yp = y;
    data_.plant->project(t, yp, data_.held, from, m);
    root_w_ += yp - y;
    store(root_w_, N_VGetArrayPointer(y_), n_);
    reinit(t, y_);
    if (t_stop_ > t) {
      if (h_last_ > 0.0) check(CVodeSetInitStep(mem_, std::min(h_last_, t_stop_ - t)), "CVodeSetInitStep");
      check(CVodeSetStopTime(mem_, t_stop_), "CVodeSetStopTime");
    }
  }
  static void check(int flag, const char* what) { solvers::cvode_check(flag, what); }

  std::unique_ptr<solvers::CvodeSolver> cv_;  ///< owns every SUNDIALS object
  N_Vector y_ = nullptr;                   ///< CVODE's state (w while anchored, else y)
  void* mem_ = nullptr;
  Anchor anchor_;
  UserData data_;
  N_Vector tmp_ = nullptr;                 ///< interpolated state (CVodeGetDky; owned by cv_)
  State w_out_ = State::Zero();            ///< w at the last output inside a step
  long max_steps_ = 0;                     ///< most steps per output (SimOptions::max_steps)
  bool roots_ = false;                     ///< the limits are root functions
  int n_ = kStates;                        ///< length of CVODE's vectors (see load)
  double chk_t_ = 0.0;                     ///< last root check, its values and those at tn_
  Roots chk_g_{}, end_g_{};
  int nr_ = 2;                             ///< root functions: 2 limits + one per MRC element + the spring's
  double tn_ = 0.0;                        ///< how far CVODE has integrated (its y_ is there)
  double h_last_ = 0.0, init_step_ = 0.0, t_stop_ = 0.0;
  bool started_ = false;
  bool pending_ = false;  ///< a root found in the last step, not applied yet
  double root_t_ = 0.0;
  State root_w_ = State::Zero();
  int root_info_[kMaxRoots] = {};
  long restarts_ = 0, corners_ = 0, slip_changes_ = 0, spring_changes_ = 0;
  bool compressed_ = false;  ///< the two-slope spring's side (Held::compressed)
  IntegratorStats total_;  ///< counters up to the last CVodeReInit
};

}  // namespace

std::unique_ptr<Integrator> make_cvode(const Plant& plant, const SimOptions& opt) {
  return std::make_unique<Cvode>(plant, opt);
}

}  // namespace piezo::sim
