#pragma once
/// @file cvode.hpp
/// The one CVODE (SUNDIALS 6.4) wrapper: a BDF integrator with a dense, banded or sparse (KLU)
/// direct linear solver and an analytic Jacobian, owned as one object. Used by the co-simulation
/// (`sim`) and the multi-stack actuator (`stacks`); no other file creates a CVODE memory.

#include <cvode/cvode.h>

#include <string>
#include <vector>

namespace piezo::solvers {

/// CVODE's name of a return flag ("CV_TOO_MUCH_WORK"), or "flag N" for an unknown one.
std::string cvode_flag_name(int flag);

/// Throws std::runtime_error "<what> failed: <flag name>" when flag < 0.
void cvode_check(int flag, const char* what);

/// The direct linear solver of the Newton iteration.
enum class CvodeLinear { dense, band, sparse };

/// Everything CVODE needs before the first step.
struct CvodeSetup {
  int n = 0;                       ///< states
  CVRhsFn rhs = nullptr;           ///< y' = f(t, y)
  CVLsJacFn jac = nullptr;         ///< J = df/dy (dense column-major, band or CSC by `linear`)
  void* user_data = nullptr;       ///< passed to rhs, jac and roots
  double rtol = 1e-6;              ///< relative tolerance
  std::vector<double> atol;        ///< n absolute tolerances
  long max_steps = 500;            ///< most internal steps per CVode() call
  double max_step = 0.0;           ///< largest step (0: CVODE's default)
  int max_order = 0;               ///< highest BDF order (0: CVODE's default, 5)
  double initial_step = 0.0;       ///< first step (0: CVODE's estimate)
  int roots = 0;                   ///< number of root functions
  CVRootFn root_fn = nullptr;      ///< g(t, y), when roots > 0
  CvodeLinear linear = CvodeLinear::dense;
  int mu = 0, ml = 0;              ///< upper and lower bandwidths (band)
  long nonzeros = 0;               ///< Jacobian non-zeros (sparse)
  bool fused_ops = false;          ///< fused vector operations on the state
};

/// CVODE's counters since the last (re)initialisation.
struct CvodeCounters {
  long steps = 0, rhs_evals = 0, jac_evals = 0, error_test_fails = 0, lin_setups = 0;
};

/// Owns a SUNDIALS context, the state, tolerance and one scratch vector, the matrix, the linear
/// solver and the CVODE memory. The state starts at zero and t = 0. CVODE's own error messages
/// are silenced: failures come back as flags. A set-up that fails releases what it created and
/// throws.
class CvodeSolver {
 public:
  explicit CvodeSolver(const CvodeSetup& setup);
  ~CvodeSolver();
  CvodeSolver(const CvodeSolver&) = delete;
  CvodeSolver& operator=(const CvodeSolver&) = delete;

  void* mem() const { return mem_; }          ///< the CVODE memory, for CVode* calls
  N_Vector y() const { return y_; }           ///< the state vector handed to CVode()
  N_Vector scratch() const { return tmp_; }   ///< a vector of length n for CVodeGetDky
  int size() const { return n_; }
  /// Counters since the last CVodeReInit (which zeroes them).
  CvodeCounters counters() const;

 private:
  void create(const CvodeSetup& setup);
  void release();

  SUNContext ctx_ = nullptr;
  N_Vector y_ = nullptr, atol_ = nullptr, tmp_ = nullptr;
  SUNMatrix A_ = nullptr;
  SUNLinearSolver ls_ = nullptr;
  void* mem_ = nullptr;
  int n_ = 0;
};

}  // namespace piezo::solvers
