#pragma once
/// @file version.hpp
/// Version of the project and of the libraries it was built with, for `--version`.

#include <string>
#include <string_view>

namespace piezo {

/// Project version, e.g. "0.1.0".
std::string_view version();
/// Git revision of the source tree at configure time, e.g. "7c8c2ca" ("unknown" outside git).
std::string_view git_revision();
/// What `<tool> --version` prints: tool, project version and revision, then the SUNDIALS,
/// NLopt, Eigen, fmt and nlohmann-json versions, one per line.
std::string version_text(std::string_view tool);

}  // namespace piezo
