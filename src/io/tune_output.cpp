#include "io/tune_output.hpp"

#include "units/quantity.hpp"

#include <cmath>
#include <filesystem>

#include <fmt/format.h>

#include "io/atomic_file.hpp"
#include "io/config_writer.hpp"
#include "io/metrics_json.hpp"
#include "io/csv_rows.hpp"
#include "io/gnuplot.hpp"

namespace piezo::io {

using namespace piezo::tune;

namespace {

nlohmann::json time_metrics(const metrics::MoveMetrics& m) {
  return to_json(m, {"rise_s", "t_sw_s", "overshoot_pct", "undershoot_pct", "settling_s"});
}

nlohmann::json loop_json(const LoopNumbers& n, Response r) {
  nlohmann::json j = time_metrics(r == Response::step ? n.step : n.move);
  j["response"] = to_string(r);
  j["gm_db"] = finite_or_null(n.gm_db);
  j["pm_deg"] = finite_or_null(n.pm_deg);
  j["bandwidth_hz"] = finite_or_null(n.bandwidth_hz);
  j["peak_s_db"] = finite_or_null(n.peak_s_db);
  j["disk_alpha"] = finite_or_null(n.disk_alpha);
  j["max_pole_radius"] = finite_or_null(n.max_pole_radius);
  j["stable"] = n.stable;
  return j;
}

nlohmann::json targets_json(const std::vector<TargetResult>& t) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& r : t)
    a.push_back({{"name", to_string(r.target.quantity)},
                 {"kind", r.target.upper() ? "max" : "min"},
                 {"limit", r.target.limit},
                 {"unit", unit_of(r.target.quantity)},
                 {"value", finite_or_null(r.value)},
                 {"model", finite_or_null(r.model)},
                 {"met", r.met},
                 {"floor", r.target.floor}});
  return a;
}
nlohmann::json limits_json(const std::vector<LimitHit>& hits) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& h : hits)
    a.push_back({{"what", h.what}, {"level", h.level}, {"unit", h.unit}, {"seconds", h.seconds}, {"words", h.words}});
  return a;
}

nlohmann::json cosim_json(const CosimNumbers& c) {
  if (!c.done) return nullptr;
  nlohmann::json j = time_metrics(c.move);
  j["status"] = c.status;
  j["samples"] = c.samples;
  if (c.samples > 1) j["worst_case"] = time_metrics(c.worst);
  j["binding_limits"] = limits_json(c.limits);
  j["disagreement"] = c.why;
  return j;
}
}  // namespace

nlohmann::json tune_report_json(const Config& cfg, const Options& opt, const Result& res) {
  const Spec& spec = res.spec;
  const FamilyResult& w = res.families.front();
  nlohmann::json j;
  j["verdict"] = to_string(res.verdict);
  j["filter"] = to_json(res.filter);
  j["stable"] = w.stable;
  j["feasible"] = w.feasible;  // the winner's own verdict (a family's fact; "termination" is the result's)
  j["termination"] = solvers::termination_name(res.termination());
  j["statement"] = res.statement;
  j["objective"] = to_string(spec.objective);
  j["objective_value"] = finite_or_null(w.objective);
  j["response"] = to_string(spec.response);
  j["seed"] = opt.seed;
  j["limits_in_force"] = describe_limits(spec);
  j["targets"] = targets_json(w.targets);
  j["model"] = loop_json(w.nominal, spec.response);
  j["model_step"] = loop_json(w.nominal, Response::step);
  if (w.nominal.has_move) j["model_reference"] = loop_json(w.nominal, Response::reference);
  if (!opt.robust.empty()) j["model_worst_case"] = loop_json(w.worst, spec.response);
  j["cosim_stage"] = cosim_json(w.cosim);
  j["binding_limits"] = limits_json(w.cosim.limits);
  if (res.verification.done) {
    nlohmann::json c = time_metrics(res.verification.cosim);
    c["status"] = res.verification.status;
    c["i_peak_a"] = finite_or_null(res.verification.cosim.i_peak);
    c["x_start_m"] = res.verification.cosim.x_start;
    c["x_end_m"] = res.verification.cosim.x_end;
    j["cosim"] = c;
  } else {
    j["cosim"] = nullptr;
  }
  const Config tc = tuned_config(cfg, w.design);
  nlohmann::json ctl = config_to_json(tc, ".")["controller"];
  ctl["printed"] = control::printed_form(tc.scenario.controller, 4);
  ctl["printed_full"] = control::printed_form(tc.scenario.controller, 17);
  j["controller"] = ctl;
  nlohmann::json rb = nlohmann::json::array();
  for (const auto& r : res.robust)
    rb.push_back({{"name", r.name},
                  {"path", r.path},
                  {"unit", r.unit},
                  {"nominal", r.nominal},
                  {"asked", {r.asked_lo, r.asked_hi}},
                  {"stable", {r.stable_lo, r.stable_hi}},
                  {"stable_pct", r.nominal != 0.0 ? nlohmann::json{100.0 * r.stable_lo / r.nominal, 100.0 * r.stable_hi / r.nominal}
                                                  : nlohmann::json(nullptr)},
                  {"lo_beyond_scan", r.lo_capped},
                  {"hi_beyond_scan", r.hi_capped},
                  {"covers_asked", r.stable_lo <= r.asked_lo + 1e-12 * std::fabs(r.asked_lo) &&
                                       r.stable_hi >= r.asked_hi - 1e-12 * std::fabs(r.asked_hi)}});
  j["robust"] = rb;
  if (!opt.robust.empty()) j["box_check"] = {{"points", res.box_points}, {"unstable", res.box_unstable}};
  nlohmann::json fam = nlohmann::json::array();
  for (const auto& f : res.families)
    fam.push_back({{"filter", to_string(f.family)},
                   {"stable", f.stable},
                   {"feasible", f.feasible},
                   {"objective_value", finite_or_null(f.objective)},
                   {"reason", f.reason},
                   {"targets", targets_json(f.targets)},
                   {"model", loop_json(f.nominal, spec.response)},
                   {"cosim", cosim_json(f.cosim)},
                   {"cosim_runs", f.cosim_runs},
                   {"printed", f.stable ? control::printed_form(control::Controller(f.design), 4) : ""},
                   {"evaluations", f.evaluations}});
  j["families"] = fam;
  j["warnings"] = res.verification.warnings;
  j["evaluations"] = res.evaluations;
  j["cosim_runs"] = res.cosim_runs;
  return j;
}

std::string tune_coefficients(const Config& cfg, const control::ControllerDesign& d) {
  const Config tc = tuned_config(cfg, d);
  const control::Controller& c = tc.scenario.controller;
  std::string s = fmt::format("C(z) = {}\n", control::printed_form(c, 4));
  s += fmt::format("sample rate {:g} Hz, delay {} sample(s), overall gain {:.17g}\n", d.sample_rate, c.delay_samples(),
                   c.gain());
  s += "section  type    design parameters                                   b0 b1 b2 / a0 a1 a2\n";
  for (std::size_t i = 0; i < d.sections.size(); ++i) {
    const auto& sd = d.sections[i];
    std::string params;
    auto add = [&](const char* name, const std::optional<double>& v) {
      if (v) params += fmt::format("{}={:.6g} ", name, *v);
    };
    add("zero", sd.zero);
    add("pole", sd.pole);
    add("frequency_hz", sd.frequency);
    add("pole_frequency_hz", sd.pole_frequency);
    add("zeta_z", sd.zeta_z);
    add("zeta_p", sd.zeta_p);
    const auto& sec = c.sections().at(i);
    s += fmt::format("{:<8} {:<7} {:<51} {:.17g} {:.17g} {:.17g} / {:.17g} {:.17g} {:.17g}\n", i,
                     control::to_string(sd.type), params, sec.b[0], sec.b[1], sec.b[2], sec.a[0], sec.a[1], sec.a[2]);
  }
  return s;
}

std::string tune_spec_echo(const Spec& spec, const Options& opt) {
  std::string s = fmt::format("limits in force (verdict: {}):\n", opt.verdict == Verdict::cosim
                                                                      ? "the co-simulated move of the full chain"
                                                                      : "the linear loop only");
  Spec shown = spec;
  if (opt.default_floors) add_default_floors(shown);
  s += describe_limits(shown);
  if (opt.effort_limits)
    s += fmt::format("  control effort along the reference move within the DAC, amplifier voltage and current ranges "
                     "(+{:g} % of each range, linear stage)\n",
                     100 * opt.effort_margin);
  return s;
}

std::string tune_summary_text(const Options& opt, const Result& res) {
  const Spec& spec = res.spec;
  std::string s = res.statement + "\n";
  if (res.families.size() > 1) {
    s += "ranking:\n";
    for (std::size_t i = 0; i < res.families.size(); ++i) s += fmt::format("  {}. {}\n", i + 1, res.families[i].reason);
  }
  const FamilyResult& w = res.families.front();
  if (w.stable) {
    s += fmt::format("controller: {}\n", control::printed_form(control::Controller(w.design), 4));
    const metrics::MoveMetrics& m = spec.response == Response::step ? w.nominal.step : w.nominal.move;
    const metrics::MoveMetrics& wc = spec.response == Response::step ? w.worst.step : w.worst.move;
    const metrics::MoveMetrics& c = w.cosim.done ? w.cosim.move : res.verification.cosim;
    const bool co = w.cosim.done || res.verification.done, robust = !res.robust.empty();
    auto t = [](double v) { return format_value(Quantity::rise, std::isnan(v) ? INFINITY : v); };
    auto pc = [](double v) { return fmt::format("{:.1f} %", v); };
    auto row = [&](const char* name, const std::string& a, const std::string& b, const std::string& x,
                   const std::string& xw) {
      std::string line = fmt::format("{:<12} {:>18}{}{}{}", name, a, co ? fmt::format(" {:>12}", x) : "",
                                     robust ? fmt::format(" {:>12}", b) : "",
                                     robust && co ? fmt::format(" {:>16}", xw) : "");
      while (!line.empty() && line.back() == ' ') line.pop_back();
      s += line + "\n";
    };
    const metrics::MoveMetrics& cw = w.cosim.worst;
    row("", fmt::format("model ({})", to_string(spec.response)), "model worst", "co-sim", "co-sim worst");
    row("rise", t(m.rise), t(wc.rise), t(c.rise), t(cw.rise));
    row("t_sw", t(m.t_sw), t(wc.t_sw), t(c.t_sw), t(cw.t_sw));
    row("overshoot", pc(m.overshoot_pct), pc(wc.overshoot_pct), pc(c.overshoot_pct), pc(cw.overshoot_pct));
    row("undershoot", pc(m.undershoot_pct), pc(wc.undershoot_pct), pc(c.undershoot_pct), pc(cw.undershoot_pct));
    row("settling", t(m.settling), t(wc.settling), t(c.settling), t(cw.settling));
    row("GM", format_value(Quantity::gm, w.nominal.gm_db), format_value(Quantity::gm, w.worst.gm_db), "", "");
    row("PM", format_value(Quantity::pm, w.nominal.pm_deg), format_value(Quantity::pm, w.worst.pm_deg), "", "");
    row("disk alpha", format_value(Quantity::disk_alpha, w.nominal.disk_alpha),
        format_value(Quantity::disk_alpha, w.worst.disk_alpha), "", "");
    for (const auto& h : w.cosim.limits) s += "limit: " + h.words + "\n";
  }
  for (const auto& r : res.robust)
    if (r.nominal == 0.0)
      s += fmt::format("robust {}: asked {}..{}, stable {}{}..{}{} (the others nominal)\n", r.name,
                       units::format(r.asked_lo, r.unit), units::format(r.asked_hi, r.unit), r.lo_capped ? "<=" : "",
                       units::format(r.stable_lo, r.unit), r.hi_capped ? ">=" : "", units::format(r.stable_hi, r.unit));
    else
    s += fmt::format("robust {}: asked {:.0f}..{:.0f} %, stable {}{:.1f}..{}{:.1f} % of the nominal {:.4g} {} "
                     "(the others nominal)\n",
                     r.name, 100 * r.asked_lo / r.nominal, 100 * r.asked_hi / r.nominal, r.lo_capped ? "<=" : "",
                     100 * r.stable_lo / r.nominal, r.hi_capped ? ">=" : "", 100 * r.stable_hi / r.nominal, r.nominal,
                     r.unit);
  if (res.box_points)
    s += fmt::format("box check: {} of {} grid points unstable\n", res.box_unstable, res.box_points);
  for (const auto& wmsg : res.verification.warnings) s += "warning: " + wmsg + "\n";
  (void)opt;
  return s;
}

void add_tune_outputs(OutputSet& outs, const std::string& dir) {
  namespace fs = std::filesystem;
  for (const char* name : {"tuned.json", "tune.json", "coefficients.txt"}) outs.add((fs::path(dir) / name).string());
}

void write_tune_outputs(OutputSet& outs, const std::string& dir, const Config& cfg, const Options& opt,
                        const Result& res) {
  namespace fs = std::filesystem;
  const Config tc = tuned_config(cfg, res.winner);
  const nlohmann::json doc = config_to_json(tc, dir);
  const nlohmann::json rep = tune_report_json(cfg, opt, res);
  const std::string coeffs = tune_coefficients(cfg, res.winner);
  write_atomically(outs.staging((fs::path(dir) / "tuned.json").string()),
                   [&](std::ostream& o) { o << doc.dump(2) << '\n'; });
  write_atomically(outs.staging((fs::path(dir) / "tune.json").string()),
                   [&](std::ostream& o) { o << rep.dump(2) << '\n'; });
  write_atomically(outs.staging((fs::path(dir) / "coefficients.txt").string()), [&](std::ostream& o) { o << coeffs; });
}

void write_tune_plots(const std::string& dir, const Result& res) {
  namespace fs = std::filesystem;
  const Curves& c = res.curves;
  const std::string step_csv = (fs::path(dir) / "step.csv").string(), bode_csv = (fs::path(dir) / "bode.csv").string();
  CsvTable st({"source", "t_s", "travel"});
  for (std::size_t k = 0; k < c.model_t.size(); ++k) st.add_row({std::string("model"), c.model_t[k], c.model_p[k]});
  for (std::size_t k = 0; k < c.cosim_t.size(); ++k) st.add_row({std::string("cosim"), c.cosim_t[k], c.cosim_p[k]});
  st.write(step_csv);
  CsvTable bd({"f_hz", "l_db", "l_deg"});
  for (std::size_t k = 0; k < c.f_hz.size(); ++k) bd.add_row({c.f_hz[k], c.l_db[k], c.l_deg[k]});
  bd.write(bode_csv);
  draw_png((fs::path(dir) / "step.png").string(), 900, 600,
               fmt::format("set datafile separator ','\nset xlabel 'time after the move starts [ms]'\n"
                           "set ylabel 'normalised travel'\nset grid\nset key bottom right\n"
                           "plot '{0}' skip 1 using (strcol(1) eq 'model' ? $2*1e3 : 1/0):3 with lines lw 2 title 'model',"
                           " '{0}' skip 1 using (strcol(1) eq 'cosim' ? $2*1e3 : 1/0):3 with lines lw 1 title 'co-simulation',"
                           " 1 lc 'black' dt 2 notitle\n",
                           step_csv));
  std::string marks;
  if (std::isfinite(c.gm_hz))
    marks += fmt::format("set arrow from {0},{1} to {0},0 lc 'red' lw 2\nset label 'GM {2:.1f} dB' at {0},{1} offset 1,-1 tc 'red'\n",
                         c.gm_hz, -c.gm_db, c.gm_db);
  std::string pmark;
  if (std::isfinite(c.pm_hz))
    pmark = fmt::format("set arrow from {0},-180 to {0},{1} lc 'blue' lw 2\nset label 'PM {2:.1f} deg' at {0},{1} offset 1,1 tc 'blue'\n",
                        c.pm_hz, -180.0 + c.pm_deg, c.pm_deg);
  draw_png((fs::path(dir) / "bode.png").string(), 900, 900,
               fmt::format("set datafile separator ','\nset multiplot layout 2,1\nset logscale x\nset grid\n"
                           "set ylabel '|L| [dB]'\n{1}plot '{0}' skip 1 using 1:2 with lines lw 2 title 'L', 0 lc 'black' dt 2 notitle\n"
                           "unset arrow\nunset label\nset xlabel 'frequency [Hz]'\nset ylabel 'arg L [deg]'\n{2}"
                           "plot '{0}' skip 1 using 1:3 with lines lw 2 title 'L', -180 lc 'black' dt 2 notitle\n"
                           "unset multiplot\n",
                           bode_csv, marks, pmark));
}

}  // namespace piezo::io
