#pragma once
/// @file identify.hpp
/// Grey-box identification of the ch. 3 actuator model (R, C, T, m, k, b; eq. 3.4) from one or
/// several open-loop captures: the measured drive replayed through the scenario's plant
/// (sim::run_driven), weighted least squares on displacement and current together (fit::solve),
/// a decaying-sinusoid nuisance for the base vibration the model lacks (ch. 3.3), and the
/// quantities a user reads off the result (resonance, damping ratio, t_p,min of eq. 2.10, T/k).
/// Parameters are changed through config::Param, so a fitted value lands in a config exactly as
/// --set would put it there. docs/fit.md describes the method and its choices.

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "fit/least_squares.hpp"
#include "identify/measurement.hpp"

namespace piezo::identify {

/// What the displacement model carries besides the actuator.
enum class Nuisance {
  none,       ///< the actuator alone
  vibration,  ///< + A e^{-(t - t_edge)/tau} sin(2 pi f (t - t_edge) + phi) from the edge on, per capture
};

/// A box for one fitted quantity, SI.
struct Bounds {
  double lower = 0, upper = 0;
};

/// An independent measurement of an actuator value (datasheet stiffness, loading-curve T, LCR
/// capacitance; §3.4.2): a Gaussian prior N(mean, sigma^2) on it, SI.
struct Prior {
  double mean = 0, sigma = 0;
};

/// The estimator's settings identify() uses by default: loose local runs in the global stage and
/// a loose BOBYQA refinement, since the Levenberg-Marquardt polish takes the estimate to full
/// precision in a few iterations (docs/fit.md: evaluation counts).
fit::Options default_solver();

/// How to fit (Ceres style: plain data, checked by validate()).
struct Options {
  std::vector<std::string> free{"C", "T", "m", "k", "b"};  ///< actuator short names (R C T m k b) to estimate
  std::vector<std::string> per_capture;   ///< of `free`: one value per capture (a joint fit's masses: {"m"})
  std::map<std::string, Bounds> bounds;   ///< by short name, or "vib_f" / "vib_tau"; default start /f .. start *f
  std::map<std::string, Prior> priors;    ///< by short name, of `free` (a Gaussian penalty in the weighted least squares)
  double bound_factor = 10.0;             ///< f of the default boxes, > 1
  Nuisance nuisance = Nuisance::vibration;
  Bounds vibration_frequency{20.0, 1000.0};  ///< [Hz] default box of f (below the actuator's resonance)
  Bounds vibration_decay{1e-3, 1.0};         ///< [s] default box of tau
  /// The estimator's stages (see default_solver); global_samples 0 means 27 p Sobol points (at
  /// least 128) here, fewer than the estimator's own default of 64 p.
  fit::Options solver = default_solver();
  /// Throws std::invalid_argument naming the offending option.
  void validate() const;
};

/// One parameter of the result, SI.
struct ParameterEstimate {
  std::string name;      ///< "C", "m", per capture "m[2]", nuisance "vib_f[1]"
  std::string unit;      ///< "F", "kg", ...
  double value = 0;
  double std_error = 0;  ///< 0 for a fixed value; +inf when the data do not determine it
  double std_error_data = 0;   ///< from the data alone (== std_error without priors)
  std::optional<Prior> prior;  ///< the prior it was given, if any
  bool fixed = false;
  bool at_bound = false;
  double lower = 0, upper = 0;
};

/// A derived quantity with its standard error (delta method on the covariance).
struct Derived {
  double value = 0, std_error = 0;
};

/// What the fitted actuator implies.
struct DerivedQuantities {
  Derived resonance_hz;   ///< f_r = sqrt(k/m) / (2 pi) [Hz]
  Derived damping_ratio;  ///< zeta = b / (2 sqrt(k m))
  Derived t_p_min;        ///< t_p,min = t_r / 3 = 1 / (3 f_r) [s] (eq. 2.10)
  Derived static_gain;    ///< T / k [m/V] (G(0) of eq. 4.2)
};

/// The fitted base vibration of one capture.
struct VibrationEstimate {
  ParameterEstimate frequency;  ///< [Hz]
  ParameterEstimate decay;      ///< [s] tau
  double amplitude = 0;         ///< [m] peak A at the edge
  double phase = 0;             ///< [rad] phi
};

/// One capture's share of the result.
struct CaptureResult {
  std::vector<std::string> files;
  solvers::Resolved format, smoothing;          ///< the scope layout and drive smoothing, given and used (Measurement)
  std::string x_channel, i_channel;             ///< names of the measured channels (empty: not measured)
  std::vector<ParameterEstimate> params;        ///< the per-capture parameters (their plain names: "m")
  model::ActuatorParams actuator;               ///< every actuator value this capture was fitted with
  std::map<std::string, double> nrmse_pct;      ///< by channel name
  std::map<std::string, double> rms;            ///< RMS error by channel name, SI
  std::map<std::string, double> sigma;          ///< the noise floor used as weight, SI
  std::optional<VibrationEstimate> vibration;
  std::optional<double> offset;                 ///< [m] fitted displacement offset (offset auto)
  DerivedQuantities derived;
  // Curves at the optimum, on the window's samples (SI); empty where a channel is not measured.
  std::vector<double> t, x_measured, x_fitted, x_nuisance, i_measured, i_fitted;
};

/// What identify() found.
struct Result {
  fit::Summary summary;                     ///< the estimator's full report (free parameters in its order)
  std::vector<ParameterEstimate> params;    ///< R C T m k b in this order (a per-capture one: capture 1's)
  std::vector<CaptureResult> captures;      ///< in the order given
  std::map<std::string, double> nrmse_pct;  ///< by channel role over all captures ("displacement", "current")
  std::vector<std::string> warnings;        ///< measurement, estimator and identifiability warnings
  /// Why the result should not be used, empty when it can: not converged, a physical parameter
  /// on its bound, residuals above 10 times the noise floor (s^2 > 100).
  std::vector<std::string> problems;
  long evaluations = 0;                     ///< model evaluations (driven runs of every capture count once)
  double seconds = 0;                       ///< wall clock (not deterministic)
};

/// Progress: model evaluations so far and the lowest cost seen.
using Progress = std::function<void(long evaluations, double best_cost)>;

/// Fits. `base` supplies the start values, the fixed parameters and the chain (sensor bandwidth,
/// divider); its integrator setting is ignored (driven runs of the linear plant are exact).
/// Throws std::invalid_argument (one line) for bad options, a parameter that is not an actuator
/// value, bounds that exclude the start, or measurements that cannot be used.
Result identify(const Config& base, const std::vector<Measurement>& data, const Options& options = {},
                const Progress& progress = {});

/// Parses a prior "k=90N/um±10%" or "k=90N/um+-9N/um" (the mean in units of the quantity, the
/// uncertainty in % of the mean or in the same units; "±" and "+-" both accepted) for R C T m k b.
/// Throws std::invalid_argument naming the text and what was expected.
std::pair<std::string, Prior> parse_prior(const Config& base, const std::string& text);

/// `base` with capture `capture`'s fitted actuator values in place (chain.mapping.x_max
/// recomputed when the base says auto), ready for piezo-sim, piezo-tune and piezo-sweep.
Config fitted_config(const Config& base, const Result& result, std::size_t capture = 0);

/// Parses a bound "m=0.1kg:2kg" (units of the quantity) or "m=50%:200%" (of the value in `base`);
/// names as in Options::bounds. Throws std::invalid_argument naming the text.
std::pair<std::string, Bounds> parse_bounds(const Config& base, const std::string& text);
/// Parses several bounds (Options::bounds) and refuses a quantity boxed twice, under any of its
/// names ("m" and "actuator.m"). Throws std::invalid_argument naming both texts.
std::map<std::string, Bounds> parse_bounds(const Config& base, const std::vector<std::string>& texts);

}  // namespace piezo::identify
