#pragma once
/// @file config_loader.hpp
/// Config file -> validated Config (scenario + tool options). Errors are config::ConfigError / std::runtime_error whose
/// message is one line naming the file and the key path.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/config.hpp"
#include "config/schema.hpp"

namespace piezo::io {

/// Parses config text strictly: a NUL byte, a duplicate key, a number that overflows a double,
/// nesting deeper than 32 levels or any syntax error is refused. Throws std::runtime_error("<source>: invalid JSON: <problem> at
/// line L, column C (key <path>)").
nlohmann::json parse_config_text(const std::string& text, const std::string& source);

/// Applies "a.b.c=value" overrides (value parsed as JSON when it is valid JSON, else a string).
/// Every key of the path must be non-empty. Throws ConfigError naming the override.
void apply_overrides(nlohmann::json& doc, const std::vector<std::string>& sets);

using config::ConfigError;

/// Builds a Config from an already parsed document; `base_dir` resolves relative CSV paths.
Config config_from_json(const nlohmann::json& doc, const std::string& base_dir, const std::string& source);

/// Reads, overrides, validates and builds. `sets` are "path=value": parameters of the typed layer
/// (config/parameters.hpp) are set on the built config, other keys edit the document before it is
/// built. Throws std::runtime_error("<file>: <path>: <problem>").
Config load_config(const std::string& path, const std::vector<std::string>& sets = {});
/// Throws std::runtime_error("<source>: ...") when the config is a multi-stack scenario
/// ("stacks", ch. 7.4), which has no lumped actuator, controller or loop: `what` names the tool
/// or command that needs one ("piezo-sim analyze").
void require_lumped(const Config& cfg, const std::string& what);
/// Throws std::runtime_error("<source>: plant: ...") when the scenario's plant is a measured
/// frequency response (plant type frd), which has no model for `what` ("piezo-tune").
void require_model(const Config& cfg, const std::string& what);

/// The default scenario the tools use without --config: `configs/default.json` in the working
/// directory if it exists, else the installed copy (<datadir>/piezo-fms/configs/default.json),
/// else the one in the source tree of this build; "configs/default.json" when none exists (the
/// loader then says it cannot open it).
std::string default_config_path();

/// Reads a two-column numeric CSV (header optional, ',' ';' or tab separated) from a regular file
/// of at most kMaxTableBytes. Throws with the file name and row number on a bad row.
void read_two_columns(const std::string& path, std::vector<double>& a, std::vector<double>& b);
/// The parsing step of read_two_columns: `text` is the file's content, `path` names it in errors.
/// Linear in the text; every number uses units::scan_number's grammar.
void parse_two_columns(const std::string& text, const std::string& path, std::vector<double>& a, std::vector<double>& b);
/// The same reader for n = cols.size() >= 2 numeric columns (the frd plant's f, magnitude,
/// phase): the first column must increase (`first` names it in the message, "time" for the
/// two-column tables); a row has exactly n cells.
void parse_columns(const std::string& text, const std::string& path, const std::vector<std::vector<double>*>& cols,
                   const char* first = "time");

}  // namespace piezo::io
