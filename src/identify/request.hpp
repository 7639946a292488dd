#pragma once
/// @file request.hpp
/// A fit as a tool is asked for it, in text: the parameters to estimate and to fix, boxes,
/// priors, the nuisance term and the seed, turned into identify::Options (and the fixes set in
/// the base scenario), and the captures checked to be distinct files.

#include <string>
#include <vector>

#include "config/config.hpp"
#include "identify/identify.hpp"

namespace piezo::identify {

/// The actuator parameters a fit estimates or fixes, by short name: R C T m k b (ch. 3).
const std::vector<std::string>& actuator_parameters();

/// The options of a fit in text, quantities with their units.
struct Request {
  std::vector<std::string> free{"C", "T", "m", "k", "b"};  ///< short names to estimate
  std::vector<std::string> fixes;        ///< NAME=VALUE of an actuator parameter ("R=1ohm"): set, not estimated
  std::vector<std::string> bounds;       ///< "m=0.1kg:2kg" or "k=50%:200%" (parse_bounds)
  std::vector<std::string> priors;       ///< "k=90N/um±10%" (parse_prior), free parameters only
  std::vector<std::string> per_capture;  ///< of `free`: one value per capture
  std::string nuisance = "vibration";    ///< "vibration" | "none"
  std::string seed = "0";                ///< shift of the global stage's Sobol points, 0..2^64-1
};

/// The options of `r`, validated; each fix is set in `base` and taken out of the free list.
/// Throws std::invalid_argument naming the value: "fix 'R=1kg': ...", "bounds '...': ...",
/// "prior 'k=...': k is also fixed ...", "nuisance 'x': ...", "seed 'x': ...".
Options make_options(Config& base, const Request& r);

/// Throws std::invalid_argument when two of `files` are one file (under two names): a joint fit
/// needs distinct captures. Files that do not exist are left to the reader.
void check_distinct_files(const std::vector<std::string>& files);

}  // namespace piezo::identify
