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

#include "control/design.hpp"
#include "lti/system.hpp"

namespace piezo::control {

class Controller {
 public:
  Controller() = default;
  /// Builds the sections of a design. Throws std::invalid_argument with the first of
  /// design.problems() when it cannot be built.
  explicit Controller(const ControllerDesign& design);
  /// A controller of raw sections (their design is kept as raw coefficients).
  /// Throws std::invalid_argument on a non-finite coefficient, Ts <= 0, or delay < 0.
  Controller(double gain, std::vector<Section> sections, double Ts, Structure structure = Structure::feedback,
             Saturation sat = {}, int delay_samples = 0);

  /// Open loop: u = x_ref (no sections, unity gain, feed-forward).
  static Controller open_loop(double Ts);

  /// C(z) including the whole-sample computation delay z^-d (discrete lti::Rational, Ts set).
  lti::Rational transfer_function() const;
  /// One sample of the difference equation: input e (error or reference) -> output u.
  double step(double e);
  /// Zero all section states and the delay line.
  void reset();
  /// C99 source implementing exactly step() (same coefficients, same order of operations).
  std::string c_code(const std::string& prefix = "piezo_ctrl") const;
  /// The same cascade as portable single-precision C99 for an MCU (TI C2000 class): a header
  /// with the state struct and the prototypes, and a source with <prefix>_init() and one
  /// <prefix>_step() per sample (sections unrolled, coefficients rounded to float, saturation and
  /// anti-windup as set). No heap, no libm, no `double`. Throws std::invalid_argument when
  /// `prefix` is not a C identifier.
  struct FloatCode {
    std::string header;  ///< <prefix>.h
    std::string source;  ///< <prefix>.c (includes "<prefix>.h")
  };
  FloatCode c_code_float(const std::string& prefix = "piezo_ctrl") const;

  /// The design this controller was built from (the source of truth for writers and parameters).
  const ControllerDesign& design() const { return design_; }
  double gain() const { return gain_; }
  double sample_time() const { return Ts_; }
  Structure structure() const { return structure_; }
  const std::vector<Section>& sections() const { return sections_; }
  const Saturation& saturation() const { return sat_; }
  int delay_samples() const { return delay_; }
  /// [s] time from the ADC sample to the DAC update (controller.computation_delay, 7.74 us on the
  /// ch. 6 MCU); 0 = the DAC updates at the sample instant. Not part of C(z): the simulator makes
  /// it an event inside the sample interval, the analysis a fractional input delay of the plant.
  double computation_delay() const { return computation_delay_; }
  /// Throws std::invalid_argument unless 0 <= tau <= Ts.
  void set_computation_delay(double tau);
  /// True if the last step() clipped its output.
  bool saturated() const { return saturated_; }
  /// Unclipped output of the last step() (for divergence checks).
  double raw_output() const { return raw_; }

 private:
  double run_sections(double e, bool freeze_integrators, bool commit);

  ControllerDesign design_;
  double gain_ = 1.0;
  std::vector<Section> sections_;
  double Ts_ = 20e-6;
  Structure structure_ = Structure::feedback;
  Saturation sat_;
  int delay_ = 0;
  double computation_delay_ = 0.0;
  // Per-section TDF-II state (s1, s2) and last output (for freezing).
  std::vector<std::array<double, 3>> state_;
  std::vector<double> delay_line_;
  std::size_t delay_pos_ = 0;
  bool saturated_ = false;
  double raw_ = 0.0;
};

/// Parses a transfer function in z written as text, of any degree, e.g. the dissertation's
/// printed form "0.296 (z-0.7)/(z-1) * (z^2-1.922z+0.966)/(z^2-1.719z+0.757)", into a gain and
/// sections. The text is read by the one transfer-function parser (lti::parse_factored: sums,
/// products, quotients, integer powers). Factors are kept as written; one of degree > 2 is split
/// at its roots into real factors of degree <= 2. The i-th numerator factor is paired with the
/// i-th denominator factor; when that leaves a section improper, numerator factors are regrouped
/// onto the denominators so every section is proper (e.g. "(z-0.5)*(z-0.6)/(z^2-1.5z+0.5)").
/// At most kMaxTfFactors factors per side (as written) and kMaxTfLength characters. Throws
/// std::invalid_argument with the position of the problem, or when the function is improper.
inline constexpr std::size_t kMaxTfLength = 1024;
inline constexpr std::size_t kMaxTfFactors = 16;
struct ParsedTf {
  double gain = 1.0;
  std::vector<Section> sections;
};
ParsedTf parse_tf(const std::string& text);

/// C(z) as the dissertation prints it, e.g. "0.296 (z-0.7)/(z-1) * (z^2-1.922z+0.966)/(z^2-1.719z+0.757)":
/// the overall gain, then each section with monic numerator and denominator, coefficients with
/// `digits` significant digits (17 round-trips through parse_tf). Delay and saturation are not part of it.
std::string printed_form(const Controller& c, int digits = 4);

}  // namespace piezo::control
