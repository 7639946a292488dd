// The one CVODE wrapper (see cvode.hpp).
#include "solvers/cvode.hpp"

#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_band.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunlinsol/sunlinsol_klu.h>
#include <sunmatrix/sunmatrix_band.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <cstdlib>
#include <stdexcept>

#include <fmt/format.h>

namespace piezo::solvers {
namespace {
void silent(int, const char*, const char*, char*, void*) {}
}  // namespace

// CVodeGetReturnFlagName returns a malloc'd string: copy it and free it.
std::string cvode_flag_name(int flag) {
  char* name = CVodeGetReturnFlagName(flag);
  std::string s = name ? name : fmt::format("flag {}", flag);
  std::free(name);
  return s;
}

void cvode_check(int flag, const char* what) {
  if (flag < 0) throw std::runtime_error(fmt::format("{} failed: {}", what, cvode_flag_name(flag)));
}

CvodeSolver::CvodeSolver(const CvodeSetup& setup) {
  try {
    create(setup);
  } catch (...) {
    release();  // what was created before the failure
    throw;
  }
}

CvodeSolver::~CvodeSolver() { release(); }

void CvodeSolver::create(const CvodeSetup& s) {
  if (s.n <= 0 || static_cast<int>(s.atol.size()) != s.n)
    throw std::invalid_argument("CVODE set-up: n states need n absolute tolerances");
  n_ = s.n;
  cvode_check(SUNContext_Create(nullptr, &ctx_), "SUNContext_Create");
  y_ = N_VNew_Serial(n_, ctx_);
  atol_ = N_VNew_Serial(n_, ctx_);
  tmp_ = N_VNew_Serial(n_, ctx_);
  if (!y_ || !atol_ || !tmp_) throw std::runtime_error("could not allocate the state vectors");
  if (s.fused_ops) N_VEnableFusedOps_Serial(y_, SUNTRUE);
  N_VConst(0.0, y_);
  N_VConst(0.0, tmp_);
  for (int i = 0; i < n_; ++i) NV_Ith_S(atol_, i) = s.atol[static_cast<std::size_t>(i)];
  mem_ = CVodeCreate(CV_BDF, ctx_);
  if (!mem_) throw std::runtime_error("CVodeCreate failed");
  cvode_check(CVodeInit(mem_, s.rhs, 0.0, y_), "CVodeInit");
  cvode_check(CVodeSetErrHandlerFn(mem_, silent, nullptr), "CVodeSetErrHandlerFn");
  cvode_check(CVodeSVtolerances(mem_, s.rtol, atol_), "CVodeSVtolerances");
  if (s.linear == CvodeLinear::band) {
    A_ = SUNBandMatrix(n_, s.mu, s.ml, ctx_);
    if (A_) ls_ = SUNLinSol_Band(y_, A_, ctx_);
  } else if (s.linear == CvodeLinear::sparse) {
    A_ = SUNSparseMatrix(n_, n_, static_cast<sunindextype>(s.nonzeros), CSC_MAT, ctx_);
    if (A_) ls_ = SUNLinSol_KLU(y_, A_, ctx_);
  } else {
    A_ = SUNDenseMatrix(n_, n_, ctx_);
    if (A_) ls_ = SUNLinSol_Dense(y_, A_, ctx_);
  }
  if (!A_ || !ls_) throw std::runtime_error("could not create the linear solver");
  cvode_check(CVodeSetLinearSolver(mem_, ls_, A_), "CVodeSetLinearSolver");
  cvode_check(CVodeSetJacFn(mem_, s.jac), "CVodeSetJacFn");
  cvode_check(CVodeSetUserData(mem_, s.user_data), "CVodeSetUserData");
  cvode_check(CVodeSetMaxNumSteps(mem_, s.max_steps), "CVodeSetMaxNumSteps");
  if (s.max_step > 0.0) cvode_check(CVodeSetMaxStep(mem_, s.max_step), "CVodeSetMaxStep");
  if (s.max_order > 0) cvode_check(CVodeSetMaxOrd(mem_, s.max_order), "CVodeSetMaxOrd");
  if (s.roots > 0) cvode_check(CVodeRootInit(mem_, s.roots, s.root_fn), "CVodeRootInit");
  if (s.initial_step > 0.0) cvode_check(CVodeSetInitStep(mem_, s.initial_step), "CVodeSetInitStep");
}

void CvodeSolver::release() {
  if (mem_) CVodeFree(&mem_);
  if (ls_) SUNLinSolFree(ls_), ls_ = nullptr;
  if (A_) SUNMatDestroy(A_), A_ = nullptr;
  if (y_) N_VDestroy(y_), y_ = nullptr;
  if (atol_) N_VDestroy(atol_), atol_ = nullptr;
  if (tmp_) N_VDestroy(tmp_), tmp_ = nullptr;
  if (ctx_) SUNContext_Free(&ctx_);
}

CvodeCounters CvodeSolver::counters() const {
  CvodeCounters c;
  CVodeGetNumSteps(mem_, &c.steps);
  CVodeGetNumRhsEvals(mem_, &c.rhs_evals);
  CVodeGetNumJacEvals(mem_, &c.jac_evals);
  CVodeGetNumErrTestFails(mem_, &c.error_test_fails);
  CVodeGetNumLinSolvSetups(mem_, &c.lin_setups);
  return c;
}

}  // namespace piezo::solvers
