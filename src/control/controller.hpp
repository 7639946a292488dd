#pragma once
/// @file controller.hpp
/// The digital controller C(z) as one object (GUIDE §7): its z-domain transfer function for
/// analysis, its difference equation for simulation and its C code for the MCU come from the
/// same coefficients, so the three cannot drift apart.
///
/// C(z) = gain * prod_i S_i(z), each S_i a first- or second-order section in z, realised in
/// transposed direct form II (numerically equivalent to the direct-form-I eq. 5.5-5.7).

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace piezo::control {

/// One section b(z)/a(z) in descending powers of z, a[0] == 1.
struct Section {
  int order = 1;                      ///< 1 or 2
  std::array<double, 3> b{0, 0, 0};   ///< b0 z^n + b1 z^(n-1) + b2 (b2 = 0 for order 1)
  std::array<double, 3> a{1, 0, 0};   ///< z^n + a1 z^(n-1) + a2
  std::string label;                  ///< "pi", "notch", "lead", "lag", "section"
  /// True when the section has a pole at z = 1 (it integrates); anti-windup freezes these.
  bool integrating() const;
};

/// Rational function in z, coefficients in descending powers; Ts is the sample time.
struct ZTransferFunction {
  std::vector<double> num;
  std::vector<double> den;
  double Ts = 0.0;
};

/// Output limits in controller (displacement) units.
struct Saturation {
  std::optional<double> min;
  std::optional<double> max;
  bool anti_windup = true;  ///< freeze integrating sections while the output is clipped
};

/// Feedback (C acts on x_ref - x_meas) or feed-forward (open loop: u = C * x_ref).
enum class Structure { feedback, feedforward };

class Controller {
 public:
  Controller() = default;
  /// Throws std::invalid_argument on a non-finite coefficient, Ts <= 0, or delay < 0.
  Controller(double gain, std::vector<Section> sections, double Ts, Structure structure = Structure::feedback,
             Saturation sat = {}, int delay_samples = 0);

  /// Open loop: u = x_ref (no sections, unity gain, feed-forward).
  static Controller open_loop(double Ts);

  /// C(z) including the computation delay z^-d.
  ZTransferFunction transfer_function() const;
  /// One sample of the difference equation: input e (error or reference) -> output u.
  double step(double e);
  /// Zero all section states and the delay line.
  void reset();
  /// C99 source implementing exactly step() (same coefficients, same order of operations).
  std::string c_code(const std::string& prefix = "piezo_ctrl") const;

  double gain() const { return gain_; }
  double sample_time() const { return Ts_; }
  Structure structure() const { return structure_; }
  const std::vector<Section>& sections() const { return sections_; }
  const Saturation& saturation() const { return sat_; }
  int delay_samples() const { return delay_; }
  /// True if the last step() clipped its output.
  bool saturated() const { return saturated_; }
  /// Unclipped output of the last step() (for divergence checks).
  double raw_output() const { return raw_; }

 private:
  double run_sections(double e, bool freeze_integrators, bool commit);

  double gain_ = 1.0;
  std::vector<Section> sections_;
  double Ts_ = 20e-6;
  Structure structure_ = Structure::feedback;
  Saturation sat_;
  int delay_ = 0;
  // Per-section TDF-II state (s1, s2) and last output (for freezing).
  std::vector<std::array<double, 3>> state_;
  std::vector<double> delay_line_;
  std::size_t delay_pos_ = 0;
  bool saturated_ = false;
  double raw_ = 0.0;
};

/// Parses the dissertation's printed form, e.g.
/// "0.296 (z-0.7)/(z-1) * (z^2-1.922z+0.966)/(z^2-1.719z+0.757)", into a gain and sections:
/// the i-th numerator factor is paired with the i-th denominator factor; when that leaves a
/// section improper, numerator factors are regrouped onto the denominators so every section is
/// proper (e.g. "(z-0.5)*(z-0.6)/(z^2-1.5z+0.5)"). Factors are polynomials in z of degree <= 2;
/// at most kMaxTfFactors per side and kMaxTfLength characters. Throws std::invalid_argument with
/// the position of the problem, or when the function is improper.
inline constexpr std::size_t kMaxTfLength = 1024;
inline constexpr std::size_t kMaxTfFactors = 16;
struct ParsedTf {
  double gain = 1.0;
  std::vector<Section> sections;
};
ParsedTf parse_tf(const std::string& text);

/// Design helpers (ch. 4.2). Zeros/poles are placed by the exact map z = exp(s Ts).
/// Notch (eq. 4.3, 4.7): zeros at (f_z, zeta_z), poles at (f_p, zeta_p), unity DC gain.
Section notch(double f_z_hz, double zeta_z, double f_p_hz, double zeta_p, double Ts);
/// PI (eq. 4.10): (z - zero)/(z - 1).
Section pi(double zero);
/// Lead (zero > pole) or lag (zero < pole) filter (eq. 4.9): (z - zero)/(z - pole), unity DC gain
/// is NOT applied (the dissertation prints the raw factor); throws if the ordering is wrong.
Section lead_lag(double zero, double pole, bool lead);

}  // namespace piezo::control
