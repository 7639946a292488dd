#pragma once
/// @file spec.hpp
/// What a tune must achieve: targets read from text with units ("rise=250us", "undershoot=10%",
/// "gm=6dB", "pm=40deg", "bandwidth=1.5kHz", "peak_s=6dB", "disk_alpha=0.5"), each an upper limit
/// (rise, t_sw, overshoot, undershoot, settling, peak_s) or a lower limit (gm, pm, bandwidth,
/// disk_alpha), the quantity
/// minimised among the candidates that meet every limit, and which response the time-domain
/// targets are read on. Parsing refuses malformed text in one line naming the target.

#include <string>
#include <vector>

namespace piezo::tune {

/// A quantity of the closed loop that a target can limit. Units inside: seconds, percent of the
/// move, dB, degrees, Hz (the units of metrics::MoveMetrics and analysis::LoopSummary); disk_alpha
/// is the disk margin alpha_max (lti/disk_margin.hpp, skew analysis.disk_skew), without unit.
enum class Quantity { rise, t_sw, overshoot, undershoot, settling, gm, pm, bandwidth, peak_s, disk_alpha };

/// "rise" | "t_sw" | "overshoot" | "undershoot" | "settling" | "gm" | "pm" | "bandwidth" | "peak_s"
/// | "disk_alpha".
std::string to_string(Quantity q);
/// Throws std::invalid_argument listing the known names.
Quantity parse_quantity(const std::string& name);
/// True for the limits read on a time response (rise, t_sw, overshoot, undershoot, settling).
bool time_domain(Quantity q);
/// True when the quantity must stay below its limit (time-domain targets and peak_s).
bool upper_limit(Quantity q);
/// The unit a value of q is printed in: "s", "%", "dB", "deg", "Hz" ("" for disk_alpha).
std::string unit_of(Quantity q);
/// A value of q with its unit, readable ("250 us", "10 %", "6 dB").
std::string format_value(Quantity q, double v);

/// Which time response the time-domain targets are read on.
enum class Response {
  step,       ///< unit step of the discretised loop (Table 4.3)
  reference,  ///< linear response to the scenario's own reference move (what the co-simulation measures)
};
std::string to_string(Response r);
/// "step" | "reference"; throws std::invalid_argument.
Response parse_response(const std::string& text);

struct Target {
  Quantity quantity = Quantity::rise;
  double limit = 0.0;  ///< in the unit of unit_of(quantity)
  std::string text;    ///< as given, for messages
  bool floor = false;  ///< a default robustness floor (add_default_floors), not asked for
  bool upper() const { return upper_limit(quantity); }
  /// True when `value` meets the limit (NaN never does).
  bool met(double value) const;
};

/// Parses "name=value": rise / t_sw / settling a positive time ("250us"), overshoot /
/// undershoot a percentage >= 0 ("10%"), gm and peak_s in dB ("6dB"; peak_s > 0), pm in degrees
/// ("40deg"), bandwidth a positive frequency ("1500Hz"), disk_alpha a number in (0, 2] ("0.5";
/// 2 at skew 0 already tolerates every gain from 0 to infinity). Throws std::invalid_argument
/// ("target 'rise=fast': ...").
Target parse_target(const std::string& text);
/// A limit of q given as its value alone ("6dB": gm >= 6 dB), text "gm>=6dB"; throws
/// std::invalid_argument naming it ("gm limit '6deg': expected a level in dB").
Target limit_target(Quantity q, const std::string& value);

/// The default robustness floors on the discretised loop: GM >= 6 dB, PM >= 40 deg.
constexpr double kFloorGmDb = 6.0;
constexpr double kFloorPmDeg = 40.0;

struct Spec {
  std::vector<Target> targets;             ///< every one must be met
  Quantity objective = Quantity::settling;  ///< minimised among the candidates that meet all
  Response response = Response::step;
  /// Throws std::invalid_argument for a quantity limited twice or an objective that cannot be
  /// minimised (gm, pm, bandwidth are maximised by their targets, not minimised).
  void validate() const;
};

/// Adds GM >= kFloorGmDb and PM >= kFloorPmDeg (marked `floor`) unless the spec limits gm or pm
/// itself (a given limit, 0 dB or 0 deg included, replaces the floor).
void add_default_floors(Spec& spec);

/// Every limit in force, one per line ("rise <= 250 us", "gm >= 6 dB (default floor)").
std::string describe_limits(const Spec& spec);

}  // namespace piezo::tune
