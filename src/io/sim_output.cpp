#include "io/sim_output.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <fmt/format.h>

#include "io/atomic_file.hpp"
#include "io/csv_rows.hpp"
#include "io/gnuplot.hpp"
#include "io/metrics_json.hpp"
#include "units/quantity.hpp"

namespace piezo::io {

using nlohmann::json;

json to_json(const sim::SimResult& r, const Config& cfg) {
  const Scenario& sc = cfg.scenario;
  json j;
  j["scenario"] = sc.name;
  j["status"] = r.status == sim::Status::ok ? "ok" : r.status == sim::Status::refused ? "refused" : "diverged";
  j["termination"] = solvers::termination_name(r.termination());
  j["message"] = r.message;
  j["warnings"] = r.warnings;
  j["integrator"] = to_json(r.integrator);
  j["moves"] = json::array();
  for (const auto& m : r.metrics) j["moves"].push_back(to_json(m));
  const auto& s = r.stats;
  j["stats"] = {{"samples", s.samples},
                {"segments_exact", s.segments_exact},
                {"segments_cvode", s.segments_cvode},
                {"handovers", s.handovers},
                {"chops", s.chops},
                {"limit_corners", s.integrator.limit_corners},
                {"steps", s.integrator.steps},
                {"rhs_evals", s.integrator.rhs_evals},
                {"jac_evals", s.integrator.jac_evals},
                {"restarts", s.integrator.restarts},
                {"dac_clipped_samples", s.dac_clipped},
                {"dac_nonlinear_samples", s.dac_nonlinear},
                {"current_limited_rows", s.current_limited},
                {"t_end_s", r.t_end_reached},
                {"wall_s", s.wall_s}};
  // The two-slope spring's side changes x = 0 located by CVODE (actuator.k_compression only).
  if (sc.actuator.asymmetric()) j["stats"]["spring_side_changes"] = s.integrator.spring_changes;
  const std::string x_max = units::format(sc.chain.x_max, "m", 6);
  j["settings"] = {{"sample_rate_hz", 1.0 / sc.controller.sample_time()},
                   {"x_max_m", sc.chain.x_max},
                   {"x_max", to_json(solvers::Resolved{cfg.x_max_auto ? "auto" : x_max, x_max})},
                   {"settling_band", sc.metrics.settling_band},
                   {"t_sw_definition", "from departure (2 % travel) to the first 100 % travel (Fig. 3.8); t_sw_from_ref_s counts from the start of the reference move"}};
  return j;
}

void write_trace_csv(const std::string& path, const sim::Trace& tr) {
  write_atomically(path, [&](std::ostream& o) {
    const auto& names = sim::Trace::names();
    for (size_t i = 0; i < names.size(); ++i) o << (i ? "," : "") << names[i];
    o << '\n';
    const auto cols = tr.columns();
    std::string line;
    for (size_t r = 0; r < tr.size(); ++r) {
      line.clear();
      for (size_t c = 0; c < cols.size(); ++c) {
        if (c) line += ',';
        line += format_number((*cols[c])[r]);  // as io::CsvTable writes numbers
      }
      line += '\n';
      o << line;
    }
  });
}

std::string metrics_table(const sim::SimResult& r, const Scenario& sc) {
  std::string s = fmt::format("{}: {}{}\n", sc.name, r.status == sim::Status::ok ? "ok" : r.status == sim::Status::refused ? "REFUSED" : "DIVERGED",
                              r.message.empty() ? "" : " - " + r.message);
  auto f = [](double v, const char* unit) { return std::isfinite(v) ? units::format(v, unit, 3) : std::string("-"); };
  s += fmt::format("{:>4} {:>10} {:>16} {:>10} {:>10} {:>8} {:>8} {:>10} {:>9} {:>9}\n", "move", "t_start", "from -> to",
                   "t_sw", "rise", "over", "under", "settling", "I_peak", "energy");
  for (size_t k = 0; k < r.metrics.size(); ++k) {
    const auto& m = r.metrics[k];
    s += fmt::format("{:>4} {:>10} {:>16} {:>10} {:>10} {:>7.1f}% {:>7.1f}% {:>10} {:>9} {:>9}\n", k + 1,
                     f(m.t_start, "s"), fmt::format("{:.3g}->{:.3g} um", m.x_start * 1e6, m.x_end * 1e6), f(m.t_sw, "s"),
                     f(m.rise, "s"), m.overshoot_pct, m.undershoot_pct, f(m.settling, "s"), f(m.i_peak, "A"),
                     f(m.energy, "J"));
    if (m.hcb_i_peak)
      s += fmt::format("     HCB: fault current at separation {}, inductor energy {}\n", f(*m.hcb_i_peak, "A"),
                       f(*m.hcb_energy, "J"));
  }
  for (const auto& w : r.warnings) s += "note: " + w + "\n";
  return s;
}

void plot_travel(const std::string& csv, const std::string& png, const std::string& title, double z0, double z1,
                 double amp_gain) {
  const std::string zoom = fmt::format("set xrange [{:.6f}:{:.6f}]\n", z0 * 1e3, z1 * 1e3);
  const std::string body =
      "set datafile separator ','\n"
      "set multiplot layout 3,1 title '" + title + "'\n"
      "set grid\nset key top right\nset ylabel 'displacement [um]'\n"
      "plot '" + csv + "' every ::1 using ($1*1e3):($2*1e6) with lines lw 2 title 'x_ref', "
      "'' every ::1 using ($1*1e3):($4*1e6) with lines lw 2 title 'x (travel)'\n" +
      zoom + "replot\n"
      "set xlabel 'time [ms]'\nset ylabel 'voltage [V]'\n" +
      fmt::format("plot '' every ::1 using ($1*1e3):10 with lines title 'V_DAC', '' every ::1 using "
                  "($1*1e3):($11/{0:g}) with lines title 'V_amp / {0:g}'\n", amp_gain) +
      "unset multiplot\n";
  draw_png(png, 1200, 1100, body);
}

void plot_vi(const std::string& csv, const std::string& png, const std::string& title, const chain::Amplifier& amp,
             double t0) {
  // Fig. 7.6-7.7 convention: current on the horizontal axis, voltage on the vertical one; the
  // amplifier's operating region as the rectangle of its limits (0 = unlimited is not drawn).
  std::string box;
  if (!amp.envelope.empty()) {  // the envelope as a closed polygon over [v_out_min, v_out_max]
    std::vector<double> vs = {amp.v_out_min};
    for (const auto& p : amp.envelope)
      if (p.v > amp.v_out_min && p.v < amp.v_out_max) vs.push_back(p.v);
    vs.push_back(amp.v_out_max);
    std::string poly = "set object 1 polygon from ";
    for (double v : vs) poly += fmt::format("{:g},{:g} to ", amp.limits_at(v).first, v);
    for (auto it = vs.rbegin(); it != vs.rend(); ++it) poly += fmt::format("{:g},{:g} to ", amp.limits_at(*it).second, *it);
    poly += fmt::format("{:g},{:g} fs empty border lc rgb 'red' lw 2\n", amp.limits_at(vs.front()).first, vs.front());
    box = poly + fmt::format("set yrange [*<{:g}:{:g}<*]\n", amp.v_out_min - 5.0, amp.v_out_max + 5.0);
  } else if (amp.i_source_max > 0.0 && amp.i_sink_max > 0.0) {
    const double il = -amp.i_sink_max, ih = amp.i_source_max;
    box = fmt::format("set object 1 rect from {0:g},{1:g} to {2:g},{3:g} fs empty border lc rgb 'red' lw 2\n"
                      "set xrange [*<{4:g}:{5:g}<*]\nset yrange [*<{6:g}:{7:g}<*]\n",
                      il, amp.v_out_min, ih, amp.v_out_max, il * 1.1, ih * 1.1, amp.v_out_min - 5.0, amp.v_out_max + 5.0);
  }
  const std::string body =
      "set datafile separator ','\nset grid\nset title '" + title + ": amplifier operating point (V-I plane)'\n"
      "set key bottom left\nset xlabel 'current [A]'\nset ylabel 'voltage [V]'\nset xzeroaxis lt -1\nset yzeroaxis lt -1\n" + box +
      fmt::format("plot '{1}' every ::1 using ($1 >= {0:.9g} ? $16 : 1/0):11 with lines lw 2 title 'amplifier (I_amp, V_amp)', "
                  "'' every ::1 using ($1 >= {0:.9g} ? $13 : 1/0):12 with lines lw 1 title 'actuator (I, Vc)'\n",
                  t0, csv);
  draw_png(png, 900, 800, body);
}

}  // namespace piezo::io
