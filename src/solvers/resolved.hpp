#pragma once
/// @file resolved.hpp
/// An option resolved when the computation runs (Ceres' *_given / *_used): what was asked
/// ("auto", or a value) and what was used. Results carry one per option that "auto" can name;
/// io writes it as {"given": ..., "used": ...}.

#include <string>

namespace piezo::solvers {

struct Resolved {
  std::string given;  ///< as the option was given ("auto", "cvode", ...)
  std::string used;   ///< what the computation used ("exact+cvode": both, in turns)
  bool operator==(const Resolved&) const = default;
};

}  // namespace piezo::solvers
