// CVODE (SUNDIALS 6.4) integrator: BDF, dense linear solver, analytic Jacobian. Restarted with
// CVodeReInit at every discrete event and bounded by CVodeSetStopTime (cf. cvDisc_dns.c).
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <string>
#include <stdexcept>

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

struct UserData {
  const Plant* plant = nullptr;
  Held held;
};

int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* ud) {
  auto* d = static_cast<UserData*>(ud);
  Eigen::Map<const State> ys(N_VGetArrayPointer(y));
  State dy;
  d->plant->derivatives(t, ys, d->held, dy);
  Eigen::Map<State>(N_VGetArrayPointer(ydot)) = dy;
  return std::isfinite(dy.sum()) ? 0 : 1;  // recoverable failure on NaN/Inf
}

int jac(sunrealtype t, N_Vector y, N_Vector, SUNMatrix J, void* ud, N_Vector, N_Vector, N_Vector) {
  auto* d = static_cast<UserData*>(ud);
  Eigen::Map<const State> ys(N_VGetArrayPointer(y));
  StateMatrix Jm;
  d->plant->jacobian(t, ys, d->held, Jm);
  // SUNDIALS dense matrices are column-major, like Eigen's default.
  Eigen::Map<StateMatrix>(SUNDenseMatrix_Data(J)) = Jm;
  return 0;
}

void silent(int, const char*, const char*, char*, void*) {}

class Cvode final : public Integrator {
 public:
  Cvode(const Plant& plant, const SimOptions& opt) {
    data_.plant = &plant;
    check(SUNContext_Create(nullptr, &ctx_), "SUNContext_Create");
    y_ = N_VNew_Serial(kStates, ctx_);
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

  void reset(double t, const State& y, const Held& h, double t_stop, bool restart) override {
    data_.held = h;
    t_ = t;
    if (restart || !started_) {
      Eigen::Map<State>(N_VGetArrayPointer(y_)) = y;
      check(CVodeReInit(mem_, t, y_), "CVodeReInit");
      last_ = {};  // CVodeReInit zeroes CVODE's counters
      ++restarts_;
      started_ = true;
      // Start with the configured step, else the step the last interval ended with: saves the
      // ramp-up after each restart.
      const double h0 = init_step_ > 0.0 ? init_step_ : h_last_;
      if (h0 > 0.0) check(CVodeSetInitStep(mem_, std::min(h0, t_stop - t)), "CVodeSetInitStep");
    }
    check(CVodeSetStopTime(mem_, t_stop), "CVodeSetStopTime");
  }

  void advance(double t_out, State& y) override {
    if (t_out > t_) {
      sunrealtype tret = t_;
      const int flag = CVode(mem_, t_out, y_, &tret, CV_NORMAL);
      if (flag < 0)
        throw std::runtime_error(fmt::format("CVODE failed at t = {:.9g} s ({})", tret, flag_name(flag)));
      t_ = t_out;
      sunrealtype h = 0;
      CVodeGetLastStep(mem_, &h);
      if (h > 0) h_last_ = h;
      accumulate();
    }
    y = Eigen::Map<const State>(N_VGetArrayPointer(y_));
  }

  IntegratorStats stats() const override {
    auto s = total_;
    s.restarts = restarts_;
    return s;
  }

 private:
  void accumulate() {
    // Counters restart at each CVodeReInit; fold their increments into the totals.
    using Getter = int (*)(void*, long*);
    const std::array<std::pair<Getter, long IntegratorStats::*>, 4> counters = {{
        {CVodeGetNumSteps, &IntegratorStats::steps},
        {CVodeGetNumRhsEvals, &IntegratorStats::rhs_evals},
        {CVodeGetNumJacEvals, &IntegratorStats::jac_evals},
        {CVodeGetNumErrTestFails, &IntegratorStats::error_test_fails},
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
  long restarts_ = 0;
  IntegratorStats total_, last_;

};

}  // namespace

std::unique_ptr<Integrator> make_cvode(const Plant& plant, const SimOptions& opt) {
  return std::make_unique<Cvode>(plant, opt);
}

}  // namespace piezo::sim
