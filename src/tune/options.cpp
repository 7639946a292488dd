#include "tune/options.hpp"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "config/parameters.hpp"
#include "config/range.hpp"
#include "text/text.hpp"
#include "units/quantity.hpp"

namespace piezo::tune {

std::string to_string(Family f) {
  switch (f) {
    case Family::none: return "none";
    case Family::notch: return "notch";
    case Family::lead: return "lead";
    case Family::lag: return "lag";
  }
  return "none";
}

Family parse_family(const std::string& text) {
  if (text == "none") return Family::none;
  if (text == "notch") return Family::notch;
  if (text == "lead") return Family::lead;
  if (text == "lag") return Family::lag;
  throw std::invalid_argument(fmt::format("filter '{}': expected notch, lag, lead, none or auto", text));
}

std::vector<Family> parse_families(const std::string& text) {
  if (text == "auto") return {Family::notch, Family::lag, Family::lead, Family::none};
  return {parse_family(text)};
}

std::string to_string(Verdict v) { return v == Verdict::cosim ? "cosim" : "model"; }

Verdict parse_verdict(const std::string& text) {
  if (text == "cosim") return Verdict::cosim;
  if (text == "model") return Verdict::model;
  throw std::invalid_argument(fmt::format("verdict '{}': expected cosim or model", text));
}

RobustRange parse_robust(const std::string& text, const Config& base) {
  RobustRange r;
  r.text = text;
  double nominal = 0.0;
  std::string unit;
  try {
    // What the tune asks beyond a range of the config (config::parse_range): a plant parameter,
    // and for a range in % a nonzero nominal value, each named as the tune names it.
    if (const auto eq = text.find('='); eq != std::string::npos && eq > 0) {
      const config::Param p = config::param(base, std::string(text::trim(std::string_view(text).substr(0, eq))));
      if (!p.info().plant)
        throw std::invalid_argument(fmt::format("{} is not a parameter of the plant (robust mode varies the actuator "
                                                "or the chain; the controller's x -> V map stays nominal)",
                                                p.path()));
      nominal = p.get(base);
      unit = p.info().unit;
      if (nominal == 0.0 && text.find('%', eq) != std::string::npos)
        throw std::invalid_argument(fmt::format("{} is 0 in the scenario, so a range in % of it is empty; give the "
                                                "bounds with units",
                                                p.path()));
    }
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("robust range '{}': {}", text, e.what()));
  }
  config::RangeRules rules;
  rules.form = "name=lo:hi, e.g. m=50%:150%";
  config::Range g;
  try {
    g = config::parse_range(base, text, rules);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("robust range ") + e.what());  // "'<text>': why"
  }
  r.name = g.name;
  r.path = g.path;
  r.relative = g.interval.relative;
  r.lo = g.interval.lo;
  r.hi = g.interval.hi;
  // Ranges so narrow or so wide that the box's evaluators would work at the edge of double
  // precision (1e-300 % of a stiffness) are refused rather than failing deep in the analysis.
  if (nominal != 0.0 && (std::fabs(g.lo_si() / nominal) < 1e-3 || std::fabs(g.hi_si() / nominal) > 1e3))
    throw std::invalid_argument(fmt::format("robust range '{}': expected bounds within 0.1 % .. 100000 % of the nominal {}",
                                            text, units::format(nominal, unit)));
  return r;
}

bool fit_to_plant(Options& opt, const Config& cfg) {
  if (!cfg.scenario.linear_plant) return false;
  opt.verdict = Verdict::model;
  opt.effort_limits = false;
  opt.verify = false;
  return true;
}

void Options::validate() const {
  if (families.empty()) throw std::invalid_argument("filter: expected at least one family");
  for (std::size_t i = 0; i < families.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (families[i] == families[j])
        throw std::invalid_argument(fmt::format("filter: {} is given twice", to_string(families[i])));
  if (global_evaluations < 0 || global_evaluations > 1000000)
    throw std::invalid_argument(fmt::format("global evaluations {}: expected 0..1000000", global_evaluations));
  if (local_evaluations < 0 || local_evaluations > 1000000)
    throw std::invalid_argument(fmt::format("local evaluations {}: expected 0..1000000", local_evaluations));
  if (global_evaluations + local_evaluations == 0) throw std::invalid_argument("evaluations: both stages are empty");
  if (robust.size() > 6) throw std::invalid_argument("robust ranges: at most 6 parameters");
  for (std::size_t i = 0; i < robust.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (robust[i].name == robust[j].name || (!robust[i].path.empty() && robust[i].path == robust[j].path))
        throw std::invalid_argument(fmt::format("robust range '{}': {} already has a range ('{}')", robust[i].text,
                                                robust[i].path.empty() ? robust[i].name : robust[i].path,
                                                robust[j].text));
  if (interior_samples < 0 || interior_samples > 1000)
    throw std::invalid_argument(fmt::format("interior samples {}: expected 0..1000", interior_samples));
  if (check_points < 2 || check_points > 101) throw std::invalid_argument("check points: expected 2..101");
  if (robust_rounds < 0 || robust_rounds > 10) throw std::invalid_argument("robust rounds: expected 0..10");
  if (!(max_pole_radius > 0.0 && max_pole_radius <= 1.0))
    throw std::invalid_argument("max pole radius: expected in (0, 1]");
  if (!(effort_margin >= 0.0 && effort_margin <= 10.0)) throw std::invalid_argument("effort margin: expected 0..10");
  if (cosim_candidates < 1 || cosim_candidates > 32)
    throw std::invalid_argument(fmt::format("co-simulation candidates {}: expected 1..32", cosim_candidates));
  if (cosim_evaluations < 0 || cosim_evaluations > 100000)
    throw std::invalid_argument(fmt::format("co-simulation evaluations {}: expected 0..100000", cosim_evaluations));
  if (threads < 0 || threads > 1024) throw std::invalid_argument(fmt::format("threads {}: expected 0..1024", threads));
  // The work estimate: loop evaluations of the two linear stages over the robust samples.
  const double n = static_cast<double>(robust.size());
  const double samples = 1.0 + (n <= 3 ? std::pow(3.0, n) : std::pow(2.0, n) + 1 + 2 * n) + interior_samples;
  const double evaluations = static_cast<double>(families.size()) * samples *
                             (static_cast<double>(global_evaluations) + 5.0 * local_evaluations) * (1 + robust_rounds);
  if (evaluations > kMaxLoopEvaluations)
    throw std::invalid_argument(fmt::format(
        "the tune would take about {:.2g} loop evaluations ({} families x {:.0f} robust samples x the evaluation "
        "budgets), more than the {:.0e} allowed (about an hour); lower the evaluations or the interior samples",
        evaluations, families.size(), samples, kMaxLoopEvaluations));
}

}  // namespace piezo::tune
