#include "identify/request.hpp"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "batch/random.hpp"
#include "config/parameters.hpp"

namespace piezo::identify {

const std::vector<std::string>& actuator_parameters() {
  static const std::vector<std::string> names{"R", "C", "T", "m", "k", "b"};
  return names;
}

namespace {

bool has(const std::vector<std::string>& v, const std::string& s) { return std::find(v.begin(), v.end(), s) != v.end(); }

/// Sets each fix in `base`; returns the fixed short names.
std::vector<std::string> apply_fixes(Config& base, const std::vector<std::string>& fixes) {
  std::vector<std::string> fixed;
  for (const auto& f : fixes) {
    const auto eq = f.find('=');
    if (eq == std::string::npos || eq == 0)
      throw std::invalid_argument(fmt::format("fix '{}': expected NAME=VALUE with an actuator parameter, e.g. R=1ohm", f));
    std::string sn = f.substr(0, eq);
    if (sn.rfind("actuator.", 0) == 0) sn = sn.substr(9);
    if (!has(actuator_parameters(), sn))
      throw std::invalid_argument(fmt::format(
          "fix '{}': '{}' is not an actuator parameter (R C T m k b); other values are changed in the base config", f, sn));
    if (has(fixed, sn)) throw std::invalid_argument(fmt::format("fix: {} is fixed twice", sn));
    fixed.push_back(sn);
    try {
      config::set_text(base, sn, f.substr(eq + 1));
    } catch (const std::exception& e) {
      throw std::invalid_argument(fmt::format("fix '{}': {}", f, e.what()));
    }
  }
  return fixed;
}

}  // namespace

Options make_options(Config& base, const Request& r) {
  Options opt;
  opt.free = r.free;
  const std::vector<std::string> fixed = apply_fixes(base, r.fixes);
  for (const auto& sn : fixed) std::erase(opt.free, sn);
  opt.bounds = parse_bounds(base, r.bounds);
  for (const auto& text : r.priors) {
    auto [name, prior] = parse_prior(base, text);
    if (has(fixed, name))
      throw std::invalid_argument(fmt::format("prior '{}': {} is also fixed: a parameter is either fixed or estimated "
                                              "with a prior, not both",
                                              text, name));
    if (!has(opt.free, name))
      throw std::invalid_argument(fmt::format("prior '{}': {} is not free (free: {}): a prior needs a parameter the fit "
                                              "estimates",
                                              text, name, fmt::join(r.free, ",")));
    if (!opt.priors.emplace(name, prior).second)
      throw std::invalid_argument(fmt::format("prior '{}': {} has a prior already, expected one per parameter", text, name));
  }
  opt.per_capture = r.per_capture;
  if (r.nuisance == "vibration") opt.nuisance = Nuisance::vibration;
  else if (r.nuisance == "none") opt.nuisance = Nuisance::none;
  else throw std::invalid_argument(fmt::format("nuisance '{}': expected vibration or none", r.nuisance));
  opt.solver.seed = batch::parse_seed(r.seed);
  opt.validate();
  return opt;
}

void check_distinct_files(const std::vector<std::string>& files) {
  for (std::size_t i = 0; i < files.size(); ++i)
    for (std::size_t j = 0; j < i; ++j) {
      std::error_code ec;
      if (std::filesystem::equivalent(files[i], files[j], ec) && !ec)
        throw std::invalid_argument(fmt::format("{}: given twice (as '{}' and '{}'): a joint fit needs distinct captures",
                                                files[i], files[j], files[i]));
    }
}

}  // namespace piezo::identify
