// CVODE (SUNDIALS 6.4) integrator: BDF, dense linear solver, analytic Jacobian. Restarted with
// CVodeReInit at every discrete event and bounded by CVodeSetStopTime (cf. cvDisc_dns.c).
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdlib>
#include <string>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <fmt/format.h>

#include "sim/integrator.hpp"

namespace piezo::sim {
namespace {

// CVodeGetReturnFlagName returns a malloc'd string: copy it and free it.
std::string flag_name(int flag) {
  char* name = CVodeGetReturnFlagName(flag);
  std::string s = name ? name : fmt::format("flag {}", flag);
  std::free(name);
  return s;
}

/// The drive side of the electrical network (amplifier stage and R_damp + C, no back-EMF)
/// integrated in closed form: phi' = A_ee phi + B_e u with the held input u, so
/// phi(t0 + s) = phi_inf + e^{A_ee s} (phi(t0) - phi_inf), evaluated through the eigenvalues of
/// the small block A_ee. CVODE integrates w = y - P phi (see make_cvode).
class DriveSide {
 public:
  explicit DriveSide(const piezo::plant::Description& d) {
    for (int i : {kVamp, kVc})
      if (d.active[i] && d.at != piezo::plant::InputAt::terminals) idx_[n_++] = i;
    if (n_ == 0) return;
    Eigen::MatrixXd Aee(n_, n_);
    be_.setZero();
    for (int r = 0; r < n_; ++r) {
      for (int c = 0; c < n_; ++c) Aee(r, c) = d.A(idx_[r], idx_[c]);
      be_[r] = d.B(idx_[r], piezo::plant::kInV);
      // Only the driving voltage may enter the electrical rows (it is held between events).
      for (int k = 0; k < kInputs; ++k)
        if (k != piezo::plant::kInV && d.B(idx_[r], k) != 0.0) return;
    }
    Eigen::EigenSolver<Eigen::MatrixXd> es(Aee);
    if (es.info() != Eigen::Success) return;
    const Eigen::MatrixXcd V = es.eigenvectors();
    const Eigen::FullPivLU<Eigen::MatrixXcd> lu(V);
    // Repeated eigenvalues (amplifier pole = 1/(RC)): no closed form here, CVODE takes it all.
    if (!lu.isInvertible() || lu.rcond() < 1e-8) return;
    for (int r = 0; r < n_; ++r) lam_[r] = es.eigenvalues()[r];
    for (int r = 0; r < n_; ++r)
      for (int c = 0; c < n_; ++c) v_(r, c) = V(r, c);
    const Eigen::MatrixXcd Vi = lu.inverse();
    for (int r = 0; r < n_; ++r)
      for (int c = 0; c < n_; ++c) vi_(r, c) = Vi(r, c);
    aee_.setZero();
    for (int r = 0; r < n_; ++r)
      for (int c = 0; c < n_; ++c) aee_(r, c) = Aee(r, c);
    const Eigen::MatrixXd inv = Aee.inverse();
    for (int r = 0; r < n_; ++r) ginf_[r] = -(inv.row(r) * be_.head(n_).matrix())(0);  // phi_inf per volt
    real_ = true;
    for (int r = 0; r < n_; ++r) real_ = real_ && lam_[r].imag() == 0.0;
    if (real_)
      for (int r = 0; r < n_; ++r) {
        lr_[r] = lam_[r].real();
        for (int c = 0; c < n_; ++c) vr_(r, c) = v_(r, c).real(), vir_(r, c) = vi_(r, c).real();
      }
    usable_ = true;
  }
  bool usable() const { return usable_; }

  /// New anchor at t0: phi(t0) from the state y there (w = 0 afterwards) or kept continuous.
  void anchor(double t0, double v, const State& y, bool from_state) {
    Vec p = from_state ? Vec() : value(t0);
    if (from_state)
      for (int r = 0; r < n_; ++r) p[r] = y[idx_[r]];
    t0_ = t0;
    v_held_ = v;
    for (int r = 0; r < n_; ++r) inf_[r] = ginf_[r] * v;
    // Modal coordinates of phi(t0) - phi_inf.
    if (real_) {
      for (int r = 0; r < n_; ++r) {
        double c = 0.0;
        for (int k = 0; k < n_; ++k) c += vir_(r, k) * (p[k] - inf_[k]);
        cr_[r] = c;
      }
      return;
    }
    for (int r = 0; r < n_; ++r) {
      std::complex<double> c = 0.0;
      for (int k = 0; k < n_; ++k) c += vi_(r, k) * (p[k] - inf_[k]);
      c0_[r] = c;
    }
  }
  /// P phi(t) as a full state vector (zero outside the electrical states).
  void add(double t, State& y, double sign) const {
    const Vec p = value(t);
    for (int r = 0; r < n_; ++r) y[idx_[r]] += sign * p[r];
  }
  /// P phi'(t) = P (A_ee phi + B_e V).
  void add_slope(double t, State& dy, double sign) const {
    const Vec p = value(t);
    for (int r = 0; r < n_; ++r) {
      double s = be_[r] * v_held_;
      for (int c = 0; c < n_; ++c) s += aee_(r, c) * p[c];
      dy[idx_[r]] += sign * s;
    }
  }

 private:
  using Vec = Eigen::Array<double, 2, 1>;
  Vec value(double t) const {
    Vec p = inf_;
    if (real_) {  // distinct real eigenvalues (the amplifier pole and 1/(R C)): no complex arithmetic
      std::array<double, 2> e{};
      for (int k = 0; k < n_; ++k) e[k] = cr_[k] * std::exp(lr_[k] * (t - t0_));
      for (int r = 0; r < n_; ++r)
        for (int k = 0; k < n_; ++k) p[r] += vr_(r, k) * e[k];
      return p;
    }
    std::array<std::complex<double>, 2> e{};
    for (int k = 0; k < n_; ++k) e[k] = c0_[k] * std::exp(lam_[k] * (t - t0_));
    for (int r = 0; r < n_; ++r) {
      std::complex<double> s = 0.0;
      for (int k = 0; k < n_; ++k) s += v_(r, k) * e[k];
      p[r] += s.real();
    }
    return p;
  }

  int n_ = 0;
  std::array<int, 2> idx_{};
  bool usable_ = false, real_ = false;
  std::array<double, 2> lr_{}, cr_{};
  Eigen::Matrix<double, 2, 2> vr_, vir_;
  std::array<std::complex<double>, 2> lam_{}, c0_{};
  Eigen::Matrix<std::complex<double>, 2, 2> v_, vi_;
  Eigen::Matrix<double, 2, 2> aee_;
  Vec be_ = Vec::Zero(), ginf_ = Vec::Zero(), inf_ = Vec::Zero();
  double t0_ = 0.0, v_held_ = 0.0;
};

struct UserData {
  const Plant* plant = nullptr;
  Held held;
  AmpMode mode = AmpMode::free;           ///< fixed between two limit crossings (root functions)
  const DriveSide* drive_side = nullptr;  ///< set while the closed form is in use
  /// The plant state y = w + P phi(t) for CVODE's state w.
  State state(double t, const double* w) const {
    State y = Eigen::Map<const State>(w);
    if (drive_side) drive_side->add(t, y, 1.0);
    return y;
  }
};

int rhs(sunrealtype t, N_Vector w, N_Vector wdot, void* ud) {
  auto* d = static_cast<UserData*>(ud);
  const State y = d->state(t, N_VGetArrayPointer(w));
  State dy;
  d->plant->derivatives(t, y, d->held, d->mode, dy);
  if (d->drive_side) d->drive_side->add_slope(t, dy, -1.0);  // w' = y' - P phi'
  Eigen::Map<State>(N_VGetArrayPointer(wdot)) = dy;
  return std::isfinite(dy.sum()) ? 0 : 1;  // recoverable failure on NaN/Inf
}

int jac(sunrealtype t, N_Vector w, N_Vector, SUNMatrix J, void* ud, N_Vector, N_Vector, N_Vector) {
  auto* d = static_cast<UserData*>(ud);
  const State y = d->state(t, N_VGetArrayPointer(w));
  StateMatrix Jm;
  d->plant->jacobian(t, y, d->held, d->mode, Jm);  // dw'/dw = dy'/dy: phi does not depend on w
  // SUNDIALS dense matrices are column-major, like Eigen's default.
  Eigen::Map<StateMatrix>(SUNDenseMatrix_Data(J)) = Jm;
  return 0;
}

// The amplifier's current limits as root functions: the mode switches exactly at the crossing.
int roots(sunrealtype t, N_Vector w, sunrealtype* g, void* ud) {
  auto* d = static_cast<UserData*>(ud);
  d->plant->limit_roots(t, d->state(t, N_VGetArrayPointer(w)), d->held, g);
  return 0;
}

void silent(int, const char*, const char*, char*, void*) {}

class Cvode final : public Integrator {
 public:
  Cvode(const Plant& plant, const SimOptions& opt) : side_(plant.description()) {
    data_.plant = &plant;
    check(SUNContext_Create(nullptr, &ctx_), "SUNContext_Create");
    y_ = N_VNew_Serial(kStates, ctx_);
    N_VEnableFusedOps_Serial(y_, SUNTRUE);  // fused linear combinations in the Nordsieck updates
    atol_ = N_VNew_Serial(kStates, ctx_);
    N_VConst(0.0, y_);
    const State sc = plant.scale();
    for (int i = 0; i < kStates; ++i) NV_Ith_S(atol_, i) = opt.atol * sc[i];
    mem_ = CVodeCreate(CV_BDF, ctx_);
    if (!mem_) throw std::runtime_error("CVodeCreate failed");
    check(CVodeInit(mem_, rhs, 0.0, y_), "CVodeInit");
    check(CVodeSetErrHandlerFn(mem_, silent, nullptr), "CVodeSetErrHandlerFn");
    check(CVodeSVtolerances(mem_, opt.rtol, atol_), "CVodeSVtolerances");
    A_ = SUNDenseMatrix(kStates, kStates, ctx_);
    ls_ = SUNLinSol_Dense(y_, A_, ctx_);
    check(CVodeSetLinearSolver(mem_, ls_, A_), "CVodeSetLinearSolver");
    check(CVodeSetJacFn(mem_, jac), "CVodeSetJacFn");
    check(CVodeSetUserData(mem_, &data_), "CVodeSetUserData");
    check(CVodeSetMaxNumSteps(mem_, opt.max_steps), "CVodeSetMaxNumSteps");
    if (opt.max_step > 0.0) check(CVodeSetMaxStep(mem_, opt.max_step), "CVodeSetMaxStep");
    if (opt.max_order > 0) check(CVodeSetMaxOrd(mem_, opt.max_order), "CVodeSetMaxOrd");
    if (plant.has_current_limit()) check(CVodeRootInit(mem_, 2, roots), "CVodeRootInit");
    init_step_ = opt.initial_step;
    if (init_step_ > 0.0) check(CVodeSetInitStep(mem_, init_step_), "CVodeSetInitStep");
  }
  ~Cvode() override {
    CVodeFree(&mem_);
    SUNLinSolFree(ls_);
    SUNMatDestroy(A_);
    N_VDestroy(y_);
    N_VDestroy(atol_);
    SUNContext_Free(&ctx_);
  }

  void reset(double t, const State& y, const Held& h, double t_stop, Jump jump) override {
    data_.held = h;
    t_ = t;
    // The closed form needs a held V (the digital loop), not a ramp or an interpolated drive.
    const bool analytic = side_.usable() && !h.drive && h.v_slope == 0.0;
    // A new target leaves y, phi and the right-hand side continuous but puts a kink into the
    // third derivative of v (phi_Vc'' jumps). Carrying the BDF history across it was measured to
    // fool the error estimate (the error against the exact path grew when the tolerances were
    // halved), so CVODE restarts there too; the closed form spares the restart the amplifier and
    // RC transients.
    bool restart = !started_ || jump != Jump::none || analytic != (data_.drive_side != nullptr);
    // phi is continuous at a change of the held target: re-anchor it there.
    if (analytic) side_.anchor(t, h.v, y, restart);
    data_.drive_side = analytic ? &side_ : nullptr;
    const AmpMode mode = data_.plant->mode_of(t, y, h);
    if (mode != data_.mode) restart = true;
    data_.mode = mode;
    if (restart) {
      State w = y;
      if (analytic) side_.add(t, w, -1.0);
      Eigen::Map<State>(N_VGetArrayPointer(y_)) = w;
      check(CVodeReInit(mem_, t, y_), "CVodeReInit");
      last_ = {};  // CVodeReInit zeroes CVODE's counters
      ++restarts_;
      started_ = true;
      // Start with the configured step, else the step the last interval ended with: saves the
      // ramp-up after each restart.
      const double h0 = init_step_ > 0.0 ? init_step_ : h_last_;
      if (h0 > 0.0) check(CVodeSetInitStep(mem_, std::min(h0, t_stop - t)), "CVodeSetInitStep");
    }
    t_stop_ = t_stop;
    check(CVodeSetStopTime(mem_, t_stop), "CVodeSetStopTime");
  }

  void advance(double t_out, State& y) override {
    while (t_out > t_) {
      sunrealtype tret = t_;
      const int flag = CVode(mem_, t_out, y_, &tret, CV_NORMAL);
      if (flag < 0)
        throw std::runtime_error(fmt::format("CVODE failed at t = {:.9g} s ({})", tret, flag_name(flag)));
      if (flag == CV_ROOT_RETURN) {
        // A limit corner at tret: switch the mode there and restart from the corner.
        int info[2] = {0, 0};
        CVodeGetRootInfo(mem_, info);
        AmpMode& m = data_.mode;
        if (info[0] > 0) m = AmpMode::source;
        else if (info[0] < 0 && m == AmpMode::source) m = AmpMode::free;
        if (info[1] < 0) m = AmpMode::sink;
        else if (info[1] > 0 && m == AmpMode::sink) m = AmpMode::free;
        ++corners_;
        accumulate();
        t_ = tret;
        check(CVodeReInit(mem_, tret, y_), "CVodeReInit");
        last_ = {};
        ++restarts_;
        if (t_stop_ > tret) {
          if (h_last_ > 0.0) check(CVodeSetInitStep(mem_, std::min(h_last_, t_stop_ - tret)), "CVodeSetInitStep");
          check(CVodeSetStopTime(mem_, t_stop_), "CVodeSetStopTime");
        }
        continue;
      }
      t_ = t_out;
      sunrealtype h = 0;
      CVodeGetLastStep(mem_, &h);
      if (h > 0) h_last_ = h;
      accumulate();
    }
    y = data_.state(t_, N_VGetArrayPointer(y_));
  }

  IntegratorStats stats() const override {
    auto s = total_;
    s.restarts = restarts_;
    s.limit_corners = corners_;
    return s;
  }

 private:
  void accumulate() {
    // Counters restart at each CVodeReInit; fold their increments into the totals.
    using Getter = int (*)(void*, long*);
    const std::array<std::pair<Getter, long IntegratorStats::*>, 5> counters = {{
        {CVodeGetNumSteps, &IntegratorStats::steps},
        {CVodeGetNumRhsEvals, &IntegratorStats::rhs_evals},
        {CVodeGetNumJacEvals, &IntegratorStats::jac_evals},
        {CVodeGetNumErrTestFails, &IntegratorStats::error_test_fails},
        {CVodeGetNumLinSolvSetups, &IntegratorStats::lin_setups},
    }};
    for (const auto& [get, field] : counters) {
      long v = 0;
      get(mem_, &v);
      total_.*field += v - last_.*field;
      last_.*field = v;
    }
  }
  static void check(int flag, const char* what) {
    if (flag < 0) throw std::runtime_error(fmt::format("{} failed ({})", what, flag));
  }

  SUNContext ctx_ = nullptr;
  N_Vector y_ = nullptr, atol_ = nullptr;
  void* mem_ = nullptr;
  SUNMatrix A_ = nullptr;
  SUNLinearSolver ls_ = nullptr;
  UserData data_;
  double t_ = 0.0, h_last_ = 0.0, init_step_ = 0.0;
  bool started_ = false;
  DriveSide side_;
  long restarts_ = 0, corners_ = 0;
  double t_stop_ = 0.0;
  IntegratorStats total_, last_;

};

}  // namespace

std::unique_ptr<Integrator> make_cvode(const Plant& plant, const SimOptions& opt) {
  return std::make_unique<Cvode>(plant, opt);
}

}  // namespace piezo::sim
