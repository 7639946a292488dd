#pragma once
/// @file parameters.hpp
/// Any scenario or option value by its config path, typed, with the schema's units and bounds:
/// `actuator.m` (short names m k T b C R), `chain.sensor.bandwidth`, `controller.gain`,
/// `controller.sections[1].frequency`, `reference.t_tail`, `simulation.output_dt`, the chapter-7
/// hardware (`chain.amplifier.i_sink_max`, `.chop_slew`, `.chop_onset`, `.chop_fraction`,
/// `chain.amplifier.envelope[0].i_sink`, `chain.branches[0].resistance`, `chain.branches[0].delay`,
/// and the text parameter `chain.driver`), a tf plant's coefficients `plant.num[0]`, `plant.den[2]`
/// (G is recomputed on set), ... An index steps into the list its path names (design
/// sections, discharge branches, envelope points); the list's length is not a parameter.
/// fit, tune, sweep and `--set` all change values through this one layer.
///
/// The rule for derived values: what the controller assumes is fixed when the config is built.
/// Changing a plant parameter (actuator, amplifier, sensor, divider) changes the true plant only;
/// the controller's x -> V map (`chain.mapping.x_max`) keeps its value, as in section 4.3, until
/// it is set again (`chain.mapping.x_max=auto` recomputes it for the present plant).

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/config.hpp"

namespace piezo::config {

/// What a parameter is. Bounds come from the schema node.
struct ParamInfo {
  std::string path;        ///< canonical key path, e.g. "controller.sections[1].frequency"
  std::string kind;        ///< unit kind of the schema ("mass"); empty for plain numbers
  std::string unit;        ///< SI unit for printing ("kg"); empty for plain numbers
  bool integer = false;    ///< integer-valued (bits, seeds, sample counts)
  bool plant = false;      ///< a property of the true plant (a change is a drift the controller does not know)
  const nlohmann::json* schema = nullptr;  ///< the schema node with the bounds
};

/// A resolved numeric parameter: get and set without parsing or lookup (for tight loops).
class Param {
 public:
  const ParamInfo& info() const { return info_; }
  const std::string& path() const { return info_.path; }
  double get(const Config& c) const;
  /// Empty when `v` is allowed (schema bounds, integer, finite), else the problem, naming the path.
  std::string check(double v) const;
  /// Sets an SI value. Throws std::invalid_argument with a one-line message naming the path when
  /// the value is out of range or the controller cannot be built from the changed design.
  void set(Config& c, double v) const;
  /// Same without throwing: returns the problem (and leaves `c` unchanged) or an empty string.
  std::string try_set(Config& c, double v) const;
  /// Sets a config value as it would appear in a file: a JSON number (integers kept exact) or a
  /// string with a unit suffix, checked by the schema validator exactly as the loader checks it.
  /// Throws std::invalid_argument naming the path.
  void set_json(Config& c, const nlohmann::json& value) const;

  // Internal: how to reach the value.
  using Ref = std::variant<double*, int*, long*, std::uint64_t*, std::optional<double>*, bool*>;
  using ScenarioRef = Ref (*)(Config&, std::size_t index);
  using DesignRef = Ref (*)(control::ControllerDesign&, std::size_t index);
  Param(ParamInfo info, ScenarioRef ref, DesignRef dref, std::size_t index)
      : info_(std::move(info)), ref_(ref), dref_(dref), index_(index) {}

 private:
  ParamInfo info_;
  ScenarioRef ref_ = nullptr;
  DesignRef dref_ = nullptr;  ///< controller design parameters: the controller is rebuilt on set
  std::size_t index_ = 0;
};

/// Resolves a path (or short name) for this config. Throws std::invalid_argument naming the path
/// and suggesting the nearest known one, or saying what is missing (a section or branch index out
/// of range, a disturbance the scenario does not have).
Param param(const Config& c, const std::string& path);
/// True if `path` names a numeric or text parameter of the layer (index ranges not checked).
bool is_parameter(const std::string& path);
/// Every numeric parameter path that exists in this config (sections, branches and envelope
/// points expanded by index).
std::vector<std::string> parameter_names(const Config& c);

double get(const Config& c, const std::string& path);
void set(Config& c, const std::string& path, double si);
/// Sets from text: a quantity with unit suffix ("0.5kg", "90N/um", "10%"), "auto" for
/// chain.mapping.x_max, true/false for flags, and the text parameters controller.tf (the printed
/// form), simulation.integrator, analysis.discretize, analysis.domain, chain.driver. Throws
/// std::invalid_argument.
void set_text(Config& c, const std::string& path, const std::string& text);
/// Applies "path=value" (a --set argument). A JSON string value ("\"...\"") is unquoted first.
void apply_assignment(Config& c, const std::string& assignment);
/// Splits "path=value"; throws std::invalid_argument for a missing '=' or an empty path.
std::pair<std::string, std::string> split_assignment(const std::string& assignment);

}  // namespace piezo::config
