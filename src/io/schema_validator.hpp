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

#include <nlohmann/json.hpp>

namespace piezo::io {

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

/// Checks `doc` against `schema`; returns a copy with quantities converted to SI numbers.
/// Throws ConfigError naming the first offending key path.
nlohmann::json validate_and_normalise(const nlohmann::json& doc, const nlohmann::json& schema);

}  // namespace piezo::io
