#pragma once
/// @file config_writer.hpp
/// Config -> JSON that io::load_config() reads back to the same Config (Config::same_as): every
/// value explicit, in SI numbers; the controller as its design sections (design parameters kept,
/// full precision), with its printed form beside it for people. Files the config refers to (pwl
/// curves) are written as paths relative to the folder the JSON goes to.

#include <string>

#include <nlohmann/json.hpp>

#include "config/config.hpp"

namespace piezo::io {

/// The config as a document. `target_dir` is the folder the document will be written to.
nlohmann::json config_to_json(const Config& c, const std::string& target_dir);
/// Writes config_to_json(c, folder of path) to `path` atomically (temporary file + rename).
void write_config(const std::string& path, const Config& c);
/// Every value `--set` (config::set_text) can change, one line each: "path  value unit" with a
/// "(plant)" mark for the plant's parameters (config::parameter_names); a multi-stack scenario,
/// which has no typed parameters, lists its stacks, simulation and metrics values in SI.
std::string parameter_table(const Config& c);

}  // namespace piezo::io
