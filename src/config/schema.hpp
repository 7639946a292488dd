#pragma once
/// @file schema_validator.hpp
/// Validates a config against configs/schema.json (embedded at build time) and normalises every
/// quantity ("x-kind" in the schema) to an SI number. Supports the JSON Schema subset the
/// schema uses: type, properties, additionalProperties, required, enum, items, minItems,
/// maxItems, maxLength, minimum, maximum, exclusiveMinimum, exclusiveMaximum, plus x-kind /
/// x-allow. Integers ("type": "integer") are range-checked exactly (no rounding through a
/// double) and returned as JSON integers; this schema is the one place config ranges live.

#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace piezo::config {

/// A bad config: `what()` is one line "<key path>: <problem>".
class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& path, const std::string& msg)
      : std::runtime_error(path.empty() ? msg : path + ": " + msg), path_(path) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

/// The scenario schema shipped as configs/schema.json.
const nlohmann::json& scenario_schema();

/// The node of the scenario schema at a key path given as keys, "[]" stepping into array items
/// ({"controller", "sections", "[]", "frequency"}); nullptr when the schema has no such key.
const nlohmann::json* schema_node(const std::vector<std::string>& keys);

/// Range check of one SI value against a schema node (minimum, maximum, exclusive bounds, integer
/// type): empty when within range, else the problem ("expected > 0 kg, got -1 kg").
std::string range_problem(double x, const nlohmann::json& node);

/// Checks `doc` against `schema`; returns a copy with quantities converted to SI numbers.
/// Throws ConfigError naming the first offending key path.
nlohmann::json validate_and_normalise(const nlohmann::json& doc, const nlohmann::json& schema);

}  // namespace piezo::config
