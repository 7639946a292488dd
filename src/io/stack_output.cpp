#include "io/stack_output.hpp"

#include <cmath>
#include <filesystem>

#include <fmt/format.h>

#include "io/atomic_file.hpp"
#include "io/csv_rows.hpp"
#include "io/gnuplot.hpp"
#include "io/metrics_json.hpp"
#include "units/quantity.hpp"

namespace piezo::io {

using nlohmann::json;

json stack_move_json(const metrics::MoveMetrics& top) {
  json move = to_json(top);
  move.erase("r_damp_loss_j");  // no R_damp here: the loss is the switches'
  move["switch_loss_j"] = top.r_loss;
  move["x_top_overshoot_pct"] = top.overshoot_pct;
  return move;
}

json to_json(const stacks::StackResult& r, const Config& cfg) {
  const auto& a = *cfg.scenario.stacks;
  json j;
  j["scenario"] = cfg.scenario.name;
  j["termination"] = solvers::termination_name(r.termination);
  j["message"] = r.message;
  json move = stack_move_json(r.top);
  move["x_top_undershoot_pct"] = r.top.undershoot_pct;
  j["moves"] = json::array({move});
  j["model"] = {{"stacks", a.count},
                {"elements_per_stack", a.elements},
                {"wave_speed_m_per_s", a.wave_speed()},
                {"transit_time_s", r.transit_time},
                {"first_mode_hz", r.first_mode_hz},
                {"full_stroke_m", r.full_stroke},
                {"stack_stiffness_n_per_m", a.stack_stiffness()},
                {"force_factor_n_per_v", a.force_factor()},
                {"capacitance_f", a.capacitance_used()},
                {"idle", a.idle_shorted ? "shorted" : "open"},
                {"triggers_s", r.triggers}};
  const auto& s = r.stats;
  j["stats"] = {{"states", s.states},
                {"linear_solver", stacks::solver_name(s.solver)},
                {"upper_bandwidth", s.mu},
                {"lower_bandwidth", s.ml},
                {"jacobian_nonzeros", s.nonzeros},
                {"steps", s.steps},
                {"rhs_evals", s.rhs_evals},
                {"jac_evals", s.jac_evals},
                {"lin_setups", s.lin_setups},
                {"error_test_fails", s.error_test_fails},
                {"restarts", s.restarts},
                {"t_end_s", r.t_end_reached}};
  return j;
}

void write_stack_trace_csv(const std::string& path, const stacks::StackTrace& tr) {
  write_atomically(path, [&](std::ostream& o) {
    const std::size_t n = tr.d.size();
    o << "t_s";
    for (std::size_t k = 1; k <= n; ++k) o << ",d" << k << "_m";
    for (std::size_t k = 1; k <= n; ++k) o << ",v" << k << "_V";
    for (std::size_t k = 1; k <= n; ++k) o << ",i" << k << "_A";
    o << '\n';
    // Rows streamed (a trace may be large), each number as io::CsvTable writes it.
    std::string line;
    for (std::size_t r = 0; r < tr.size(); ++r) {
      line = format_number(tr.t[r]);
      for (const auto* col : {&tr.d, &tr.v, &tr.i})
        for (std::size_t k = 0; k < n; ++k) line += ',' + format_number((*col)[k][r]);
      line += '\n';
      o << line;
    }
  });
}

std::string stack_table(const stacks::StackResult& r, const Scenario& sc) {
  const auto& a = *sc.stacks;
  const auto& m = r.top;
  auto f = [](double v, const char* u) { return std::isnan(v) ? std::string("-") : units::format(v, u); };
  std::string s = fmt::format("scenario {}: {} stacks x {} elements ({} states, {} solver, bandwidth {})\n", sc.name,
                              a.count, a.elements, r.stats.states, stacks::solver_name(r.stats.solver), r.stats.mu);
  s += fmt::format("  stress wave {} per stack (v = {}), first mode {}, full stroke {}\n", f(r.transit_time, "s"),
                   f(a.wave_speed(), "m/s"), f(r.first_mode_hz, "Hz"), f(r.full_stroke, "m"));
  if (a.trigger.times.empty()) {
    s += fmt::format("  triggers from {} every {} ({}; idle stacks {})\n", f(a.trigger.start, "s"), f(a.trigger.delay, "s"),
                     a.trigger.top_down ? "top down" : "bottom up", a.idle_shorted ? "shorted" : "open");
  } else {
    std::string t;
    for (double x : r.triggers) t += (t.empty() ? "" : ", ") + f(x, "s");
    s += fmt::format("  triggers (bottom first) at {} (idle stacks {})\n", t, a.idle_shorted ? "shorted" : "open");
  }
  s += fmt::format("  top: rise {} (10-90 %), t_sw {}, overshoot {:.2f} %, undershoot {:.2f} %, settling {}\n",
                   f(m.rise, "s"), f(m.t_sw, "s"), m.overshoot_pct, m.undershoot_pct, f(m.settling, "s"));
  s += fmt::format("  supply: peak current {}, energy {} (both directions), switch loss {}\n", f(m.i_peak, "A"),
                   f(m.energy, "J"), f(m.r_loss, "J"));
  if (!r.usable()) s += "  stopped: " + r.message + "\n";
  return s;
}

void plot_stacks(const std::string& csv, const std::string& png, const std::string& title, int count) {
  std::string plot = "plot ";
  for (int k = 1; k <= count; ++k)
    plot += fmt::format("{}'{}' every ::1 using ($1*1e6):(${}*1e6) with lines lw 2 title 'd_{}'", k > 1 ? ", " : "",
                        k > 1 ? "" : csv, k + 1, k);
  const std::string body = "set datafile separator ','\nset grid\nset key bottom right\nset title '" + title +
                           "'\nset xlabel 'time [us]'\nset ylabel 'stack top displacement [um]'\n" + plot + "\n";
  draw_png(png, 1100, 700, body);
}

namespace {
json point_json(const stacks::DelayPoint& p) {
  json j = stack_move_json(p.top);
  j["delay_s"] = p.delay;
  j["termination"] = solvers::termination_name(p.termination);
  return j;
}
}  // namespace

json delay_json(const stacks::DelaySearchResult& r, const Scenario& sc) {
  json j;
  j["scenario"] = sc.name;
  j["transit_time_s"] = r.transit_time;
  j["best"] = point_json(r.best);
  j["best_delay_in_transits"] = r.best.delay / r.transit_time;
  j["simultaneous"] = point_json(r.simultaneous);
  j["evaluations"] = r.evaluations;
  j["message"] = r.message;
  return j;
}

std::pair<std::string, std::string> add_delay_outputs(OutputSet& outs, const std::string& dir) {
  const std::string csv = (std::filesystem::path(dir) / "delays.csv").string();
  const std::string js = (std::filesystem::path(dir) / "delay.json").string();
  outs.add(csv);
  outs.add(js);
  return {csv, js};
}

void write_delay_outputs(OutputSet& outs, const std::string& dir, const stacks::DelaySearchResult& r, const Scenario& sc) {
  const std::string csv = (std::filesystem::path(dir) / "delays.csv").string();
  const std::string js = (std::filesystem::path(dir) / "delay.json").string();
  write_atomically(outs.staging(csv), [&](std::ostream& o) {
    o << "delay_s,ok";
    for (const auto& c : move_metrics_columns("top_")) o << ',' << c;
    o << '\n';
    for (const auto& p : r.grid) {
      o << fmt::format("{:.9g},{}", p.delay, p.usable() ? 1 : 0);  // the column "ok": the point ran to its end
      for (double v : move_metrics_values(p.top)) o << fmt::format(",{:.9g}", v);
      o << '\n';
    }
  });
  const json j = delay_json(r, sc);
  write_atomically(outs.staging(js), [&](std::ostream& o) { o << j.dump(2) << '\n'; });
  outs.commit();
}

std::string delay_table(const stacks::DelaySearchResult& r, const Scenario& sc) {
  auto f = [](double v, const char* u) { return std::isnan(v) ? std::string("-") : units::format(v, u); };
  return fmt::format("scenario {}: stress wave {} per stack\n"
                     "  simultaneous: top overshoot {:.2f} %, undershoot {:.2f} %, rise {}\n"
                     "  best delay {} ({:.2f} transits): top overshoot {:.2f} %, undershoot {:.2f} %, rise {}, t_sw {}\n"
                     "  {}\n",
                     sc.name, f(r.transit_time, "s"), r.simultaneous.top.overshoot_pct, r.simultaneous.top.undershoot_pct,
                     f(r.simultaneous.top.rise, "s"), f(r.best.delay, "s"), r.best.delay / r.transit_time,
                     r.best.top.overshoot_pct, r.best.top.undershoot_pct, f(r.best.top.rise, "s"), f(r.best.top.t_sw, "s"),
                     r.message);
}

}  // namespace piezo::io
