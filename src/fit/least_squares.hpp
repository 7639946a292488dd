#pragma once
/// @file least_squares.hpp
/// Model-independent weighted nonlinear least squares with honest uncertainty (Ceres style: a
/// plain Problem, an Options struct checked by validate(), a Summary with messages).
///
/// The caller owns the model: a callback maps a parameter vector theta (SI values, in the order
/// the parameters were given) to n residuals that are already weighted, r_i = (y_i - yhat_i) /
/// sigma_i. The estimator minimises cost = 1/2 sum r_i^2 inside the box [lower, upper].
///
/// Parameterisation: a parameter whose lower bound is > 0 (a strictly positive physical value:
/// C, T, m, k, b, a frequency, a time constant) is optimised in log space, u = ln(theta); the
/// others in linear space. Both are then mapped affinely onto [0, 1] over the box, so every
/// coordinate the optimisers see has the same scale. Results (values, standard errors,
/// covariance) are always reported for theta itself, in SI.
///
/// Stages (docs/fit.md):
///  1. global: the start point and the first `global_samples` points of a Sobol sequence over the
///     transformed box are evaluated; NLopt LN_BOBYQA runs loosely from the `global_starts` best
///     distinct points;
///  2. refine: LN_BOBYQA from the best of those with tight tolerances;
///  3. polish: Levenberg-Marquardt (Eigen, central-difference Jacobian, projected on the box),
///     which takes the estimate to full precision (BOBYQA alone stops a few digits short);
///  4. statistics at the optimum: Jacobian by central differences, covariance s^2 (J^T J)^-1
///     with s^2 = SSR / (n - p), or the Newey-West sandwich for residuals correlated in time,
///     standard errors, correlations, condition number, NRMSE fit % per
///     residual block, warnings.
/// Everything is deterministic: same problem, same options (seed), bit-identical Summary apart
/// from `seconds`.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "solvers/termination.hpp"

namespace piezo::fit {

/// Residual callback: writes n weighted residuals for the parameter vector theta (p values, SI).
/// Returns false when the model cannot be evaluated there (unstable, solver failure): that point
/// costs Options::failure_cost. Non-finite residuals count as a failure too. Exceptions thrown by
/// the callback are not caught: they leave solve() unchanged.
using ResidualFunction = std::function<bool(const double* theta, double* residuals)>;

/// How a parameter is transformed for the optimisers.
enum class Scale {
  automatic,  ///< log when lower > 0, else linear
  linear,
  log,        ///< requires lower > 0
};

/// One free parameter (fixed ones stay inside the caller's callback).
struct Parameter {
  std::string name;   ///< unique, used in reports and warnings ("k", "m[2]")
  double start = 0;   ///< start value, inside [lower, upper]
  double lower = 0;   ///< finite lower bound (the global stage needs a box)
  double upper = 0;   ///< finite upper bound, > lower
  Scale scale = Scale::automatic;
};

/// A contiguous range of residuals that forms one measured channel ("x", "i", "x[capture 2]").
/// `measured` holds the unweighted data y and `sigma` the weights that the callback used
/// (r = (y - yhat) / sigma): one value for the whole block or one per sample. The block's NRMSE
/// fit % is computed from them (see nrmse_fit_percent).
struct ResidualBlock {
  std::string name;
  std::size_t begin = 0;          ///< index of the first residual of the block
  std::vector<double> measured;   ///< y, its size is the block's length
  std::vector<double> sigma{1.0}; ///< size 1 or measured.size(), all > 0
  /// Quantisation step of the readings (unit of `measured`), 0 if none. With
  /// Options::correlated_residuals, every run of equal readings is taken to carry one unknown
  /// rounding error, uniform over one step (variance step^2 / 12) and the same for the whole
  /// run: a reading that sits on one level for a long time gives one piece of information about
  /// that level, not one per sample.
  double resolution = 0;
};

/// An independent measurement of one parameter (a datasheet stiffness, an LCR capacitance): a
/// Gaussian prior theta_j ~ N(mean, sigma^2). It adds the residual (theta_j - mean) / sigma to the
/// cost the optimisers see, and its information 1 / sigma^2 to the covariance of the estimate.
struct Prior {
  std::size_t parameter = 0;  ///< index into Problem::parameters
  double mean = 0;            ///< SI
  double sigma = 0;           ///< SI, > 0
  bool operator==(const Prior&) const = default;
};

/// The estimation problem.
struct Problem {
  std::vector<Parameter> parameters;
  std::size_t num_residuals = 0;
  ResidualFunction residuals;
  std::vector<ResidualBlock> blocks;  ///< optional; each gets an NRMSE fit %
  std::vector<Prior> priors;          ///< optional; at most one per parameter
  /// Throws std::invalid_argument with one line naming the offending parameter or block.
  void validate() const;
};

/// Solver options. Defaults suit 2-10 parameters and a callback of up to ~1 ms.
struct Options {
  int global_samples = 0;            ///< Sobol points in the global stage; 0 = 64 * p (at least 128)
  int global_starts = 4;             ///< loose local runs from the best distinct points; 0 = no global stage
  int global_max_evaluations = 0;    ///< per local run of the global stage; 0 = 100 * (p + 1)
  double global_xtol = 1e-4;         ///< absolute x tolerance of those runs, on the [0, 1] scale
  double refine_xtol = 1e-10;        ///< absolute x tolerance of the BOBYQA refinement, [0, 1] scale
  int refine_max_evaluations = 0;    ///< 0 = 500 * (p + 1)
  bool polish = true;                ///< Levenberg-Marquardt polish after the refinement
  int polish_max_iterations = 100;
  double polish_tolerance = 1e-14;   ///< stop when the largest step ([0, 1] scale) falls below it, or the predicted decrease below the cost's rounding level
  double jacobian_relative_step = 1e-5;  ///< central-difference step, relative to max(|theta_j|, 1e-3 * box width)
  double correlation_threshold = 0.95;   ///< |correlation| above it is reported as a warning
  /// Covariance robust to residuals correlated in time (coarse quantisation, unmodelled
  /// dynamics): the Newey-West sandwich (J^T J)^-1 S (J^T J)^-1, S the Bartlett-weighted
  /// long-run covariance of the scores J_k r_k within each block, its window chosen per block by
  /// Sokal's rule on the scores (BlockFit::correlation_time). A standard error is never reported
  /// below the one for independent residuals. Residuals outside every block count as independent.
  bool correlated_residuals = true;
  double bound_tolerance = 1e-6;     ///< a parameter within this fraction of the box of a bound is "at the bound"
  double failure_cost = 1e30;        ///< cost of a point the callback cannot evaluate
  std::uint64_t seed = 0;            ///< 0 = plain Sobol points; otherwise a digital shift derived from it
  /// Throws std::invalid_argument naming the offending option.
  void validate() const;
};

/// Model evaluations per stage.
struct Evaluations {
  long global_samples = 0;
  long global_local = 0;
  long refine = 0;
  long polish = 0;
  long jacobian = 0;   ///< for the statistics at the optimum
  long failed = 0;     ///< callback returned false or non-finite residuals (all stages)
  long total() const { return global_samples + global_local + refine + polish + jacobian; }
  bool operator==(const Evaluations&) const = default;
};

/// One estimated parameter.
struct Estimate {
  std::string name;
  double value = 0;      ///< SI
  double std_error = 0;  ///< SI; +inf when the covariance does not exist (rank-deficient J, n <= p)
  /// SI: the standard error from the data alone (equal to std_error when the parameter and the
  /// ones it is correlated with have no prior)
  double std_error_data = 0;
  double lower = 0, upper = 0;
  bool log_scale = false;
  bool at_bound = false;
  bool operator==(const Estimate&) const = default;
};

/// NRMSE fit of one residual block.
struct BlockFit {
  std::string name;
  std::size_t size = 0;
  double nrmse_pct = 0;    ///< 100 (1 - ||y - yhat|| / ||y - mean(y)||); 100 = perfect, can be < 0
  double rms = 0;          ///< RMS of the unweighted error y - yhat, in the block's unit
  /// Largest integrated autocorrelation time of the block's scores J_kj r_k in samples,
  /// tau = 1 + 2 sum rho(l) over Sokal's window (the smallest W >= 5 tau(W)); 1 for white
  /// residuals (Options::correlated_residuals).
  double correlation_time = 1;
  bool operator==(const BlockFit&) const = default;
};

/// The outcome of the covariance stage at the optimum (as Ceres' Covariance stands beside its
/// solver): the standard errors it gives and the blocks' correlation times. The matrices
/// themselves are in the Summary (covariance, correlation, their data-only forms, the Jacobian).
struct Covariance {
  bool available = false;               ///< the Jacobian gave a covariance (n > p, no zero column)
  std::vector<double> std_error;        ///< per parameter in SI; +inf without a covariance
  std::vector<double> correlation_time; ///< per residual block (1 for independent residuals)
};

/// What solve() found.
struct Summary {
  /// converged (the refinement/polish met its tolerance at a finite cost and the residuals could
  /// be evaluated there); no_convergence (a finite cost, a tolerance not met); failure (the model could not
  /// be evaluated at the optimum or anywhere tried).
  solvers::Termination termination = solvers::Termination::failure;
  std::string message;         ///< why the last stage stopped, in words
  bool usable() const { return solvers::usable(termination); }
  double initial_cost = 0;     ///< cost at the start point
  double cost = 0;             ///< 1/2 SSR at the optimum
  double ssr = 0;              ///< sum of squared weighted residuals of the data (the priors' terms excluded)
  double prior_ssr = 0;        ///< sum of squared prior residuals ((theta - mean) / sigma)^2; cost = (ssr + prior_ssr) / 2
  double residual_variance = 0;///< s^2 = SSR / (n - p) (about 1 when the sigmas are right); NaN if n <= p
  std::size_t num_residuals = 0;
  std::vector<Estimate> parameters;
  std::vector<double> theta;   ///< the optimum, same order as Problem::parameters
  Eigen::MatrixXd jacobian;    ///< n x p, d r / d theta at the optimum (central differences)
  Eigen::MatrixXd covariance;  ///< p x p, s^2 (J^T J)^-1 in SI; with priors: (Cov_data^-1 + diag(1/sigma^2))^-1
  Eigen::MatrixXd correlation; ///< p x p, of `covariance`
  Eigen::MatrixXd covariance_data;   ///< p x p, from the data alone (== covariance without priors)
  Eigen::MatrixXd correlation_data;  ///< p x p, of `covariance_data`
  double condition_number = 0; ///< sigma_max / sigma_min of J with unit-norm columns (unit independent)
  std::vector<BlockFit> blocks;
  std::vector<double> residuals;  ///< weighted residuals of the data at the optimum (num_residuals of them)
  std::vector<std::string> warnings;
  Evaluations evaluations;
  double seconds = 0;          ///< wall clock; the only non-deterministic field
  /// One line: cost, evaluations, termination.
  std::string brief_report() const;
  /// Several lines: parameters +- stderr, correlations, blocks, warnings.
  std::string full_report() const;
};

/// Runs the stages above. Throws std::invalid_argument for an invalid problem or options (one line).
Summary solve(const Problem& problem, const Options& options = {});

/// NRMSE fit %: 100 (1 - ||y - yhat|| / ||y - mean(y)||), the convention of MATLAB's `compare`
/// and `goodnessOfFit(..., 'NRMSE')`. Throws std::invalid_argument for different sizes, an empty
/// y or a constant y.
double nrmse_fit_percent(const std::vector<double>& measured, const std::vector<double>& fitted);

/// The first `count` points (index 1, 2, ...: the origin is skipped) of the Sobol sequence in
/// `dim` dimensions (Joe-Kuo direction numbers, dim <= 31), row-major count x dim in [0, 1).
/// A non-zero seed applies a digital shift (XOR) derived from it. Throws for dim out of range.
std::vector<double> sobol_points(int dim, int count, std::uint64_t seed = 0);

}  // namespace piezo::fit
