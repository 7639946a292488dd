#pragma once
/// @file config.hpp
/// Everything one config file holds: the scenario (the system) and the options of the tools that
/// run it. io::load_config() builds it; config::set() changes a value by path; io::write_config()
/// writes it back.

#include <string>
#include <vector>

#include "analysis/analysis_options.hpp"
#include "scenario/scenario.hpp"
#include "sim/options.hpp"

namespace piezo {

struct Config {
  Scenario scenario;
  sim::SimOptions sim;              ///< "simulation" section
  analysis::AnalysisOptions analysis;  ///< "analysis" section: defaults of piezo-sim analyze
  /// chain.mapping.x_max was given as "auto" (resolved when it was given: scenario.chain.x_max);
  /// reported as given / used, not part of same_as().
  bool x_max_auto = false;

  /// Every problem of the scenario and the options, one line each; empty when all tools can run.
  std::vector<std::string> problems() const;
  /// Same scenario (Scenario::same_as) and same options.
  bool same_as(const Config& o) const { return scenario.same_as(o.scenario) && sim == o.sim && analysis == o.analysis; }
};

}  // namespace piezo
