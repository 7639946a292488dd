// piezo-fit's report, residuals, summary table and plot.
#include "io/fit_output.hpp"
#include "io/metrics_json.hpp"

#include <cmath>
#include <filesystem>

#include <fmt/format.h>

#include "io/atomic_file.hpp"
#include "io/config_writer.hpp"
#include "io/csv_rows.hpp"
#include "io/gnuplot.hpp"
#include "units/quantity.hpp"

namespace piezo::io {

namespace {

using nlohmann::json;

/// A number for JSON: non-finite values (a standard error the data cannot give) become null.

json param_json(const identify::ParameterEstimate& p) {
  json j = {{"value", p.value}, {"stderr", finite_or_null(p.std_error)}, {"unit", p.unit}, {"fixed", p.fixed}};
  if (!p.fixed) {
    j["lower"] = p.lower;
    j["upper"] = p.upper;
    j["at_bound"] = p.at_bound;
    j["rel_stderr_pct"] = finite_or_null(100.0 * p.std_error / std::fabs(p.value));
    if (p.prior) {
      j["prior"] = {{"mean", p.prior->mean}, {"sigma", p.prior->sigma}};
      j["stderr_data"] = finite_or_null(p.std_error_data);
    }
  }
  return j;
}

json derived_json(const identify::DerivedQuantities& d) {
  auto one = [](const identify::Derived& x, const char* unit) {
    return json{{"value", x.value}, {"stderr", finite_or_null(x.std_error)}, {"unit", unit}};
  };
  return {{"resonance_hz", one(d.resonance_hz, "Hz")},
          {"damping_ratio", one(d.damping_ratio, "")},
          {"t_p_min_s", one(d.t_p_min, "s")},
          {"static_gain_m_per_v", one(d.static_gain, "m/V")}};
}

std::string with_se(double v, double se, const std::string& unit) {
  // Dimensionless values (a damping ratio) print as plain numbers: "35.8 m" would read as metres.
  auto f = [&](double x) { return unit.empty() ? fmt::format("{:.4g}", x) : units::format(x, unit); };
  if (!std::isfinite(se)) return f(v) + " +- (undetermined)";
  if (v == 0.0) return fmt::format("{} +- {}", f(v), f(se));  // no relative error of a zero value
  return fmt::format("{} +- {} ({:.2g} %)", f(v), f(se), 100 * se / std::fabs(v));
}

}  // namespace

json fit_json(const identify::Result& r) {
  const auto& s = r.summary;
  json j;
  j["termination"] = solvers::termination_name(s.termination);
  j["message"] = s.message;
  j["params"] = json::object();
  for (const auto& p : r.params) j["params"][p.name] = param_json(p);
  std::vector<std::string> names;
  for (const auto& e : s.parameters) names.push_back(e.name);
  json m = json::array();
  for (Eigen::Index i = 0; i < s.correlation.rows(); ++i) {
    json row = json::array();
    for (Eigen::Index k = 0; k < s.correlation.cols(); ++k) row.push_back(finite_or_null(s.correlation(i, k)));
    m.push_back(row);
  }
  j["correlation"] = {{"names", names}, {"matrix", m}};
  bool priors = false;
  for (const auto& p : r.params) priors |= p.prior.has_value();
  if (priors) {  // the correlations of the data alone, beside those with the priors
    json md = json::array();
    for (Eigen::Index i = 0; i < s.correlation_data.rows(); ++i) {
      json row = json::array();
      for (Eigen::Index k = 0; k < s.correlation_data.cols(); ++k) row.push_back(finite_or_null(s.correlation_data(i, k)));
      md.push_back(row);
    }
    j["correlation_without_prior"] = {{"names", names}, {"matrix", md}};
  }
  j["nrmse_pct"] = json::object();
  if (r.captures.size() == 1) {
    for (const auto& [ch, v] : r.captures.front().nrmse_pct) j["nrmse_pct"][ch] = v;
  } else {
    for (const auto& [role, v] : r.nrmse_pct) j["nrmse_pct"][role] = v;
  }
  j["derived"] = derived_json(r.captures.front().derived);
  json caps = json::array();
  for (const auto& c : r.captures) {
    json cj;
    cj["files"] = c.files;
    cj["format"] = to_json(c.format);
    cj["input_smoothing"] = to_json(c.smoothing);
    cj["params"] = json::object();
    for (const auto& p : c.params) cj["params"][p.name] = param_json(p);
    cj["nrmse_pct"] = c.nrmse_pct;
    cj["rms"] = c.rms;
    cj["noise_sigma"] = c.sigma;
    cj["derived"] = derived_json(c.derived);
    if (c.vibration) {
      cj["vibration"] = {{"frequency_hz", param_json(c.vibration->frequency)},
                         {"decay_s", param_json(c.vibration->decay)},
                         {"amplitude_m", c.vibration->amplitude},
                         {"phase_rad", c.vibration->phase}};
    }
    if (c.offset) cj["offset_m"] = *c.offset;
    caps.push_back(cj);
  }
  j["captures"] = caps;
  j["evaluations"] = r.evaluations;
  j["evaluations_by_stage"] = {{"global_samples", s.evaluations.global_samples},
                               {"global_local", s.evaluations.global_local},
                               {"refine", s.evaluations.refine},
                               {"polish", s.evaluations.polish},
                               {"jacobian", s.evaluations.jacobian},
                               {"failed", s.evaluations.failed}};
  j["blocks"] = json::array();
  for (const auto& b : s.blocks)
    j["blocks"].push_back({{"name", b.name}, {"samples", b.size}, {"nrmse_pct", finite_or_null(b.nrmse_pct)}, {"rms", b.rms},
                           {"correlation_time_samples", b.correlation_time}});
  j["residual_variance"] = finite_or_null(s.residual_variance);
  j["condition_number"] = finite_or_null(s.condition_number);
  j["num_residuals"] = s.num_residuals;
  j["warnings"] = r.warnings;
  j["problems"] = r.problems;
  j["trustworthy"] = r.problems.empty();
  return j;
}

std::string residuals_csv(const identify::Result& r) {
  CsvTable t({"capture", "t_s", "x_measured_m", "x_fitted_m", "x_residual_m", "x_nuisance_m", "i_measured_a", "i_fitted_a",
              "i_residual_a"});
  const double nan = std::nan("");
  for (std::size_t c = 0; c < r.captures.size(); ++c) {
    const auto& cr = r.captures[c];
    const bool x = !cr.x_measured.empty(), i = !cr.i_measured.empty();
    for (std::size_t k = 0; k < cr.t.size(); ++k) {
      t.add_row({static_cast<std::int64_t>(c + 1), cr.t[k], x ? cr.x_measured[k] : nan, x ? cr.x_fitted[k] : nan,
                 x ? cr.x_measured[k] - cr.x_fitted[k] : nan, x ? cr.x_nuisance[k] : nan, i ? cr.i_measured[k] : nan,
                 i ? cr.i_fitted[k] : nan, i ? cr.i_measured[k] - cr.i_fitted[k] : nan});
    }
  }
  return t.str();
}

std::string fit_table(const identify::Result& r) {
  const auto& s = r.summary;
  std::string o = fmt::format("fit: {} ({} model evaluations, cost {:.6g}, s^2 = {:.3g})\n",
                              s.termination == solvers::Termination::converged ? "converged" : "NOT converged: " + s.message, r.evaluations, s.cost,
                              s.residual_variance);
  bool priors = false;
  for (const auto& p : r.params) priors |= p.prior.has_value();
  for (const auto& p : r.params) {
    if (p.fixed) o += fmt::format("  {:<3} {}  (fixed)\n", p.name, units::format(p.value, p.unit));
    else o += fmt::format("  {:<3} {}{}\n", p.name, with_se(p.value, p.std_error, p.unit), p.at_bound ? "  AT BOUND" : "");
  }
  if (priors) {
    o += "  prior and posterior (the data alone give the last column):\n";
    for (const auto& p : r.params)
      if (p.prior)
        o += fmt::format("  {:<3} prior {}   posterior {}   data alone +- {}\n", p.name,
                         with_se(p.prior->mean, p.prior->sigma, p.unit), with_se(p.value, p.std_error, p.unit),
                         std::isfinite(p.std_error_data) ? units::format(p.std_error_data, p.unit) : "(undetermined)");
    // The strongest correlation of each parameter with a prior, with and without the priors.
    for (const auto& p : r.params) {
      if (!p.prior) continue;
      Eigen::Index i = -1, best = -1;
      for (std::size_t k = 0; k < s.parameters.size(); ++k)
        if (s.parameters[k].name == p.name) i = static_cast<Eigen::Index>(k);
      if (i < 0) continue;
      for (Eigen::Index k = 0; k < s.correlation_data.cols(); ++k)
        if (k != i && (best < 0 || std::fabs(s.correlation_data(i, k)) > std::fabs(s.correlation_data(i, best)))) best = k;
      if (best >= 0)
        o += fmt::format("  {:<3} strongest correlation r({}, {}) = {:+.6f} without the priors, {:+.6f} with\n", p.name, p.name,
                         s.parameters[static_cast<std::size_t>(best)].name, s.correlation_data(i, best), s.correlation(i, best));
    }
    // Correlations with the priors (below the diagonal) and of the data alone (above it).
    o += "  correlation: with the priors below the diagonal, without them above\n";
    std::string head = "      ";
    for (const auto& e : s.parameters) head += fmt::format(" {:>8}", e.name);
    o += head + "\n";
    for (Eigen::Index i = 0; i < s.correlation.rows(); ++i) {
      o += fmt::format("    {:<8}", s.parameters[static_cast<std::size_t>(i)].name);
      for (Eigen::Index k = 0; k < s.correlation.cols(); ++k)
        o += k == i ? fmt::format(" {:>8}", "1") : fmt::format(" {:+8.4f}", k < i ? s.correlation(i, k) : s.correlation_data(i, k));
      o += "\n";
    }
  }
  for (std::size_t c = 0; c < r.captures.size(); ++c) {
    const auto& cr = r.captures[c];
    std::string files;
    for (const auto& f : cr.files) files += (files.empty() ? "" : ", ") + f;
    o += fmt::format("capture {}: {}\n", c + 1, files);
    for (const auto& p : cr.params) o += fmt::format("  {:<3} {}\n", p.name, with_se(p.value, p.std_error, p.unit));
    for (const auto& [ch, v] : cr.nrmse_pct)
      o += fmt::format("  fit {:<6} {:6.2f} %   (rms error {}, noise floor {})\n", ch, v,
                       units::format(cr.rms.at(ch), ch == cr.x_channel ? "m" : "A"),
                       units::format(cr.sigma.at(ch), ch == cr.x_channel ? "m" : "A"));
    const auto& d = cr.derived;
    o += fmt::format("  resonance {}, damping ratio {}, t_p,min {} (eq. 2.10), T/k {}\n",
                     with_se(d.resonance_hz.value, d.resonance_hz.std_error, "Hz"),
                     with_se(d.damping_ratio.value, d.damping_ratio.std_error, ""),
                     with_se(d.t_p_min.value, d.t_p_min.std_error, "s"),
                     with_se(d.static_gain.value, d.static_gain.std_error, "m/V"));
    if (cr.vibration)
      o += fmt::format("  base vibration (nuisance): {} peak at {}, decay {}\n", units::format(cr.vibration->amplitude, "m"),
                       with_se(cr.vibration->frequency.value, cr.vibration->frequency.std_error, "Hz"),
                       with_se(cr.vibration->decay.value, cr.vibration->decay.std_error, "s"));
    if (cr.offset) o += fmt::format("  displacement offset (auto): {}\n", units::format(*cr.offset, "m"));
  }
  for (const auto& w : r.warnings) o += "warning: " + w + "\n";
  for (const auto& p : r.problems) o += "NOT TRUSTWORTHY: " + p + "\n";
  return o;
}

void plot_fit(const std::string& png, const std::string& csv, const identify::Result& r) {
  const std::size_t nc = r.captures.size();
  std::string body = fmt::format("set datafile separator ','\nset key top right\nset grid\nset multiplot layout 2,{}\n", nc);
  for (int row = 0; row < 2; ++row) {
    for (std::size_t c = 0; c < nc; ++c) {
      const bool x = row == 0;
      const auto& cr = r.captures[c];
      if ((x && cr.x_measured.empty()) || (!x && cr.i_measured.empty())) {
        body += "set multiplot next\n";
        continue;
      }
      const int col = x ? 3 : 7;
      const double scale = x ? 1e6 : 1.0;
      body += fmt::format("set title 'capture {} - {}'\nset xlabel 't [ms]'\nset ylabel '{}'\n", c + 1,
                          x ? "displacement" : "current", x ? "x [um]" : "I [A]");
      body += fmt::format(
          "plot '{0}' every ::1 using ($1=={1} ? $2*1e3 : 1/0):(${2}*{3}) with lines lc rgb '#999999' title 'measured', "
          "'' every ::1 using ($1=={1} ? $2*1e3 : 1/0):(${4}*{3}) with lines lw 2 lc rgb '#c00000' title 'fitted'\n",
          csv, c + 1, col, scale, col + 1);
    }
  }
  body += "unset multiplot\n";
  draw_png(png, 700 * static_cast<int>(nc), 800, body);
}

namespace {
std::string fitted_name(std::size_t c) { return c == 0 ? "fitted.json" : fmt::format("fitted-capture{}.json", c + 1); }
}  // namespace

std::vector<std::string> add_fit_outputs(OutputSet& outs, const std::string& dir, std::size_t captures, bool plot) {
  namespace fs = std::filesystem;
  outs.set_owner("piezo-fit");  // an earlier fit's outputs that this one does not write are removed, nothing else
  std::vector<std::string> names{"fit.json", "residuals.csv"};
  for (std::size_t c = 0; c < captures; ++c) names.push_back(fitted_name(c));
  if (plot) names.emplace_back("fit.png");
  std::vector<std::string> paths;
  for (const auto& n : names) {
    paths.push_back((fs::path(dir) / n).string());
    outs.add(paths.back());
  }
  return paths;
}

void write_fit_outputs(OutputSet& outs, const std::string& dir, const identify::Result& r, const Config& base,
                       const std::string& first_file, bool plot) {
  namespace fs = std::filesystem;
  auto in_dir = [&](const std::string& n) { return outs.staging((fs::path(dir) / n).string()); };
  const nlohmann::json j = fit_json(r);
  write_atomically(in_dir("fit.json"), [&](std::ostream& o) { o << j.dump(2) << '\n'; });
  const std::string csv = residuals_csv(r);
  write_atomically(in_dir("residuals.csv"), [&](std::ostream& o) { o << csv; });
  const std::string stem = fs::path(first_file).stem().string();
  for (std::size_t c = 0; c < r.captures.size(); ++c) {
    Config fc = identify::fitted_config(base, r, c);
    fc.scenario.name = stem + (c == 0 ? "-fitted" : fmt::format("-fitted-capture{}", c + 1));
    write_config(in_dir(fitted_name(c)), fc);
  }
  // The plot is drawn from the staged residuals, so that it is one of the set (and its manifest).
  if (plot) plot_fit(in_dir("fit.png"), in_dir("residuals.csv"), r);
  outs.commit();
}

nlohmann::json loading_curve_json(const fit::LoadingCurveResult& r) {
  return {{"T_em", {{"value", r.T_em}, {"stderr", r.T_em_std_error}, {"unit", "N/V"}}},
          {"slope_m_per_v", {{"value", r.slope}, {"stderr", r.slope_std_error}}},
          {"window_v", {r.v_from, r.v_to}},
          {"points", r.points},
          {"residual_rms_m", r.residual_rms}};
}

std::string loading_curve_text(const fit::LoadingCurveResult& r, double k) {
  return fmt::format("T_em = {} +- {} (slope {} +- {} over {} .. {}, {} points, k = {})\n", units::format(r.T_em, "N/V"),
                     units::format(r.T_em_std_error, "N/V"), units::format(r.slope, "m/V"),
                     units::format(r.slope_std_error, "m/V"), units::format(r.v_from, "V"), units::format(r.v_to, "V"),
                     r.points, units::format(k, "N/m"));
}

}  // namespace piezo::io
