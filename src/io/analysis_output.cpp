#include "io/analysis_output.hpp"

#include <array>
#include <cmath>
#include <filesystem>
#include <limits>

#include <fmt/format.h>

#include "io/atomic_file.hpp"
#include "io/csv_rows.hpp"
#include "io/gnuplot.hpp"
#include "io/metrics_json.hpp"
#include "plant/state_space.hpp"
#include "units/quantity.hpp"

namespace piezo::io {

using nlohmann::json;

namespace {

json tf_json(const lti::Rational& r) {
  json j{{"num", r.num}, {"den", r.den}};
  if (r.domain == lti::Domain::discrete) {
    j["variable"] = "z";
    j["sample_time_s"] = r.Ts;
  } else {
    j["variable"] = "s/w0";
    j["w0_rad_s"] = r.w0;
  }
  return j;
}

json root_json(const analysis::Root& q, bool discrete) {
  json j;
  if (discrete) j = {{"z_re", q.v.real()}, {"z_im", q.v.imag()}, {"radius", q.radius}};
  j["s_re"] = finite_or_null(q.s.real());
  j["s_im"] = finite_or_null(q.s.imag());
  j["wn_hz"] = finite_or_null(q.wn_hz);
  j["zeta"] = finite_or_null(q.zeta);
  return j;
}

json roots_json(const std::vector<analysis::Root>& v, bool discrete) {
  json a = json::array();
  for (const auto& q : v) a.push_back(root_json(q, discrete));
  return a;
}

std::string fq(double hz) { return std::isfinite(hz) ? units::format(hz, "Hz", 4) : std::string("-"); }
std::string ft(double s) { return std::isfinite(s) ? units::format(s, "s", 4) : std::string("-"); }

double db(lti::Complex v) { return 20.0 * std::log10(std::abs(v)); }
// dB of a magnitude for the table, without a "-0.00" for values a rounding below 0 dB.
double db_shown(double mag) {
  const double d = 20.0 * std::log10(mag);
  return std::abs(d) < 0.005 ? 0.0 : d;
}
}  // namespace

// Every margin as a list plus the nearest ones (gm_db, pm_deg, dm_s with their frequencies).
static void put_margins(json& j, const lti::Margins& mg, bool disc, double Ts) {
  j["margins"] = json::array();
  for (const auto& m : mg.gain)
    j["margins"].push_back({{"type", "gain"}, {"value", finite_or_null(m.value)}, {"unit", "dB"}, {"freq_hz", m.freq_hz}});
  for (const auto& m : mg.phase)
    j["margins"].push_back({{"type", "phase"}, {"value", m.value}, {"unit", "deg"}, {"freq_hz", m.freq_hz}});
  for (const auto& m : mg.delay) {
    json d{{"type", "delay"}, {"value", m.value}, {"unit", "s"}, {"freq_hz", m.freq_hz}};
    if (disc) d["samples"] = m.value / Ts;
    j["margins"].push_back(d);
  }
  j["gm_db"] = finite_or_null(mg.gm.value);
  j["gm_freq_hz"] = finite_or_null(mg.gm.freq_hz);
  j["pm_deg"] = finite_or_null(mg.pm.value);
  j["pm_freq_hz"] = finite_or_null(mg.pm.freq_hz);
  j["dm_s"] = finite_or_null(mg.dm.value);
  j["dm_freq_hz"] = finite_or_null(mg.dm.freq_hz);
}

// Infinite ends of the gain interval (a disk reaching 0 or infinity) print as null.
static json disk_json(const lti::DiskMargin& dm) {
  return {{"alpha", finite_or_null(dm.alpha)},
          {"gm_db", {finite_or_null(dm.gm_lo_db), finite_or_null(dm.gm_hi_db)}},
          {"pm_deg", finite_or_null(dm.pm_deg)},
          {"w_rad_s", finite_or_null(dm.w_rad_s)},
          {"skew", dm.skew}};
}

/// |S| and |T| peaks, the modulus margin and the disk margin of a model or a measured loop.
template <class Result>
static void put_peaks(json& j, const Result& r) {
  j["sensitivity_peak"] = finite_or_null(r.sensitivity_peak.value);
  j["sensitivity_peak_hz"] = finite_or_null(r.sensitivity_peak.freq_hz);
  j["modulus_margin"] = finite_or_null(1.0 / r.sensitivity_peak.value);
  j["disk_margin"] = disk_json(r.disk_margin);
  j["closed_loop_peak"] = finite_or_null(r.closed_loop_peak.value);
  j["closed_loop_peak_hz"] = finite_or_null(r.closed_loop_peak.freq_hz);
}

json to_json(const analysis::AnalysisResult& r, const Scenario& sc) {
  const bool disc = r.options.loop.domain == lti::Domain::discrete;
  json j;
  j["scenario"] = sc.name;
  j["domain"] = disc ? "discrete" : "continuous";
  if (disc) {
    j["discretize"] = lti::to_string(r.options.loop.method);
    j["sample_time_s"] = r.plant.Ts;
    j["prewarp_hz"] = r.options.loop.prewarp_hz;
    j["plant_delay_samples"] = r.options.loop.plant_delay_samples;
    j["controller_delay_samples"] = sc.controller.delay_samples();
  }
  j["chain_dynamics"] = r.options.loop.chain_dynamics;
  put_margins(j, r.margins, disc, r.plant.Ts);
  j["bandwidth_hz"] = finite_or_null(r.bandwidth_hz);
  put_peaks(j, r);
  j["plant_peak"] = finite_or_null(r.plant_peak.value);
  j["plant_peak_hz"] = finite_or_null(r.plant_peak.freq_hz);
  j["plant_bandwidth_hz"] = finite_or_null(r.plant_bandwidth_hz);
  j["stable"] = r.stable;
  j["feedback"] = r.feedback;
  if (disc) j["max_pole_radius"] = finite_or_null(r.max_pole_radius);
  else j["max_pole_real_rad_s"] = finite_or_null(r.max_pole_real);
  j["poles"] = roots_json(r.poles, disc);
  j["zeros"] = roots_json(r.zeros, disc);
  j["dominant_pole"] = r.dominant >= 0 ? root_json(r.poles[static_cast<std::size_t>(r.dominant)], disc) : json(nullptr);
  j["plant_poles"] = roots_json(r.plant_poles, disc);
  j["plant_zeros"] = roots_json(r.plant_zeros, disc);
  j["controller_poles"] = roots_json(r.controller_poles, disc);
  j["controller_zeros"] = roots_json(r.controller_zeros, disc);
  // The step's own subset of the move metrics; overshoot and undershoot mean nothing unbounded.
  const json m = to_json(r.step.m);
  j["step"] = {{"duration_s", r.options.report.step_duration},
               {"bounded", r.step.bounded},
               {"final_value", finite_or_null(r.step.final_value)},
               {"rise_s", m["rise_s"]},
               {"overshoot_pct", r.step.bounded ? m["overshoot_pct"] : json(nullptr)},
               {"undershoot_pct", r.step.bounded ? m["undershoot_pct"] : json(nullptr)},
               {"t_peak_s", m["t_peak_s"]},
               {"settling_s", m["settling_s"]},
               {"settling_band", r.settling_band}};
  if (r.has_move) {
    const json mm = to_json(r.move.m);
    j["move"] = {{"t_start_s", mm["t_start_s"]},
                 {"x_start_m", mm["x_start_m"]},
                 {"x_end_m", mm["x_end_m"]},
                 {"bounded", r.move.bounded},
                 {"t_sw_s", mm["t_sw_s"]},
                 {"rise_s", mm["rise_s"]},
                 {"overshoot_pct", r.move.bounded ? mm["overshoot_pct"] : json(nullptr)},
                 {"undershoot_pct", r.move.bounded ? mm["undershoot_pct"] : json(nullptr)},
                 {"settling_s", mm["settling_s"]}};
  }
  lti::Poly gn, gd;
  if (sc.linear_plant) {
    j["plant_type"] = sc.linear_plant->type;
    j["transfer_functions"] = json::object();
  } else {
    plant::actuator_tf_s(sc.actuator, gn, gd);
    j["transfer_functions"] = {{"actuator_eq4_2", {{"num", gn}, {"den", gd}, {"variable", "s"}, {"unit", "m/V"}}}};
  }
  j["transfer_functions"].update(json{{"plant_continuous", tf_json(r.plant_continuous)},
                             {"plant", tf_json(r.plant)},
                             {"controller", tf_json(r.controller)},
                             {"loop", tf_json(r.loop)},
                             {"closed_loop", tf_json(r.closed)}});
  if (r.hysteresis.lin.active) {
    const auto& h = r.hysteresis;
    j["hysteresis"] = {{"linearisation", "small-signal stiffness of the sticking MRC elements"},
                       {"x_op_m", h.lin.x_op}, {"v_op", h.lin.v_op}, {"h_op_v", h.lin.h_op},
                       {"direction", h.lin.direction}, {"sticking", h.lin.sticking}, {"elements", h.lin.elements},
                       {"k_stick_v_per_c", h.lin.k_stick},
                       {"off", {{"gm_db", finite_or_null(h.gm_off.value)}, {"pm_deg", finite_or_null(h.pm_off.value)},
                                {"dm_s", finite_or_null(h.dm_off.value)}}},
                       {"delta", {{"gm_db", finite_or_null(h.dgm_db)}, {"pm_deg", finite_or_null(h.dpm_deg)},
                                  {"dm_s", finite_or_null(h.ddm_s)}}}};
  }
  j["notes"] = r.notes;
  return j;
}

std::string analysis_table(const analysis::AnalysisResult& r, const Scenario& sc) {
  const bool disc = r.options.loop.domain == lti::Domain::discrete;
  std::string s;
  const std::string plant = sc.linear_plant ? fmt::format("linear plant ({})", sc.linear_plant->type)
                                            : fmt::format("chain dynamics {}", r.options.loop.chain_dynamics ? "on" : "off");
  if (disc && sc.linear_plant && sc.linear_plant->G.domain == lti::Domain::discrete)
    s += fmt::format("{}: discrete loop C(z) G(z) at {} (Ts {}), {}\n", sc.name, fq(1.0 / r.plant.Ts), ft(r.plant.Ts), plant);
  else if (disc)
    s += fmt::format("{}: discrete loop C(z) G_d(z), G(s) -> {} at {} (Ts {}), {}\n", sc.name,
                     lti::to_string(r.options.loop.method), fq(1.0 / r.plant.Ts), ft(r.plant.Ts), plant);
  else
    s += fmt::format("{}: continuous loop C(s) G(s), {}\n", sc.name, plant);
  s += fmt::format("  plant      |G| -3 dB at {}, peak {:.2f} dB at {} (G(s), DC gain {:.4g})\n",
                   fq(r.plant_bandwidth_hz), db_shown(r.plant_peak.value), fq(r.plant_peak.freq_hz),
                   r.plant_continuous.dc_gain());
  s += "  margins   ";
  if (r.margins.gain.empty() && r.margins.phase.empty()) s += " none (no crossing)\n";
  else s += "\n";
  for (const auto& m : r.margins.gain) s += fmt::format("    gain   {:>9.3f} dB  at {}\n", m.value, fq(m.freq_hz));
  for (std::size_t i = 0; i < r.margins.phase.size(); ++i) {
    const auto& m = r.margins.phase[i];
    const auto& d = r.margins.delay[i];
    s += fmt::format("    phase  {:>9.3f} deg at {}   delay margin {}{}\n", m.value, fq(m.freq_hz), ft(d.value),
                     disc ? fmt::format(" ({:.2f} samples)", d.value / r.plant.Ts) : "");
  }
  auto mg = [](const lti::MarginPoint& m, const char* unit) {
    return std::isfinite(m.value) ? fmt::format("{:.3f} {} at {}", m.value, unit, fq(m.freq_hz)) : std::string("inf");
  };
  s += fmt::format("  minimum    GM {}, PM {}, DM {}\n", mg(r.margins.gm, "dB"), mg(r.margins.pm, "deg"),
                   ft(r.margins.dm.value));
  s += fmt::format("  {} {}, {}, bandwidth {}\n", r.feedback ? "closed loop" : "r -> y (open loop)",
                   r.stable ? "stable" : "UNSTABLE",
                   disc ? fmt::format("max |z| = {:.6f}", r.max_pole_radius)
                        : fmt::format("max Re(s) = {:.4g} rad/s", r.max_pole_real),
                   fq(r.bandwidth_hz));
  if (r.stable)
    s += fmt::format("  peaks      |T| {:.2f} dB at {}{}\n", db_shown(r.closed_loop_peak.value),
                     fq(r.closed_loop_peak.freq_hz),
                     r.feedback ? fmt::format(", |S| {:.2f} dB at {} (modulus margin {:.3f})",
                                              db_shown(r.sensitivity_peak.value),
                                              fq(r.sensitivity_peak.freq_hz), 1.0 / r.sensitivity_peak.value)
                                : std::string());
  if (std::isfinite(r.disk_margin.alpha)) {
    const lti::DiskMargin& dm = r.disk_margin;
    auto db = [](double v) { return std::isfinite(v) ? fmt::format("{:+.3f}", v) : std::string(v < 0 ? "-inf" : "+inf"); };
    s += fmt::format("  disk       alpha {:.4f} (skew {:g}): gain {} .. {} dB with phase +-{:.3f} deg{}\n", dm.alpha,
                     dm.skew, db(dm.gm_lo_db), db(dm.gm_hi_db), dm.pm_deg,
                     std::isfinite(dm.w_rad_s) ? fmt::format(" at {} ({:.4g} rad/s)", fq(dm.w_rad_s / (2.0 * M_PI)), dm.w_rad_s)
                     : std::isinf(dm.w_rad_s) ? std::string(" at infinity") : std::string());
  }
  if (r.dominant >= 0) {
    const auto& p = r.poles[static_cast<std::size_t>(r.dominant)];
    s += fmt::format("  dominant   {} = {:.6f} {} {:.6f}j   wn {}, zeta {:.4f}\n", disc ? "z" : "s",
                     p.v.real(), p.v.imag() < 0 ? "-" : "+", std::abs(p.v.imag()), fq(p.wn_hz), p.zeta);
  }
  const auto& m = r.step.m;
  if (r.step.bounded)
    s += fmt::format("  step       rise {}, overshoot {:.2f} %, undershoot {:.2f} %, settling {} ({:g} %), final {:.4g}\n",
                     ft(m.rise), m.overshoot_pct, m.undershoot_pct, ft(m.settling), r.settling_band * 100,
                     r.step.final_value);
  else
    s += "  step       unbounded (unstable loop)\n";
  if (r.has_move && r.move.bounded) {
    const auto& mm = r.move.m;
    s += fmt::format("  move       {:.3g} -> {:.3g} um at {}: t_sw {}, overshoot {:.2f} %, undershoot {:.2f} % (linear)\n",
                     mm.x_start * 1e6, mm.x_end * 1e6, ft(mm.t_start), ft(mm.t_sw), mm.overshoot_pct, mm.undershoot_pct);
  }
  for (const auto& n : r.notes) s += "  note: " + n + "\n";
  return s;
}

static void write_bode_rows(const std::string& path, const std::vector<analysis::BodeRow>& rows) {
  CsvTable t({"f_hz", "Gc_db", "Gc_deg", "G_db", "G_deg", "C_db", "C_deg", "L_db", "L_deg", "T_db", "T_deg", "S_db", "S_deg"});
  // Phases are unwrapped along the grid, starting from the principal value at f_min.
  std::array<double, 6> prev{}, off{};
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& b = rows[i];
    const std::array<lti::Complex, 6> v{b.Gc, b.G, b.C, b.L, b.T, b.S};
    CsvRow row{b.f_hz};
    for (std::size_t k = 0; k < 6; ++k) {
      double ph = std::arg(v[k]) * 180.0 / M_PI;
      if (i > 0) {
        while (ph + off[k] - prev[k] > 180.0) off[k] -= 360.0;
        while (ph + off[k] - prev[k] < -180.0) off[k] += 360.0;
      }
      ph += off[k];
      prev[k] = ph;
      row.push_back(db(v[k]));
      row.push_back(ph);
    }
    t.add_row(std::move(row));
  }
  t.write(path);
}

void write_bode_csv(const std::string& path, const analysis::AnalysisResult& r) { write_bode_rows(path, r.bode); }
void write_bode_csv(const std::string& path, const analysis::FrdAnalysis& r) { write_bode_rows(path, r.bode); }

json to_json(const analysis::FrdAnalysis& r, const Scenario& sc) {
  const bool disc = r.options.loop.domain == lti::Domain::discrete;
  json j;
  j["scenario"] = sc.name;
  j["plant_type"] = "frd";
  j["domain"] = disc ? "discrete" : "continuous";
  if (disc) {
    j["sample_time_s"] = sc.controller.sample_time();
    j["plant_delay_samples"] = r.options.loop.plant_delay_samples;
    j["controller_delay_samples"] = sc.controller.delay_samples();
  }
  j["data_points"] = r.bode.size();
  j["data_f_min_hz"] = r.f_min_hz;
  j["data_f_max_hz"] = r.f_max_hz;
  j["margins_positive"] = r.margins_positive;
  put_margins(j, r.margins, disc, sc.controller.sample_time());
  put_peaks(j, r);
  j["notes"] = r.notes;
  return j;
}

std::string analysis_table(const analysis::FrdAnalysis& r, const Scenario& sc) {
  const bool disc = r.options.loop.domain == lti::Domain::discrete;
  const double Ts = sc.controller.sample_time();
  std::string s = disc ? fmt::format("{}: discrete loop C(z) G(jw) ZOH at {} (Ts {}), measured plant (frd)\n", sc.name,
                                     fq(1.0 / Ts), ft(Ts))
                       : fmt::format("{}: continuous loop C(s) G(jw), measured plant (frd)\n", sc.name);
  s += fmt::format("  data       {} points, {} .. {}\n", r.bode.size(), fq(r.f_min_hz), fq(r.f_max_hz));
  s += r.margins.gain.empty() && r.margins.phase.empty() ? "  margins    none (no crossing)\n" : "  margins\n";
  for (const auto& m : r.margins.gain) s += fmt::format("    gain   {:>9.3f} dB  at {}\n", m.value, fq(m.freq_hz));
  for (std::size_t i = 0; i < r.margins.phase.size(); ++i)
    s += fmt::format("    phase  {:>9.3f} deg at {}   delay margin {}\n", r.margins.phase[i].value,
                     fq(r.margins.phase[i].freq_hz), ft(r.margins.delay[i].value));
  if (!r.margins_positive) s += "  closed loop UNSTABLE (a negative margin, the open loop taken as stable)\n";
  else s += fmt::format("  peaks      |T| {:.2f} dB at {}, |S| {:.2f} dB at {} (modulus margin {:.3f})\n",
                   db_shown(r.closed_loop_peak.value), fq(r.closed_loop_peak.freq_hz), db_shown(r.sensitivity_peak.value),
                   fq(r.sensitivity_peak.freq_hz), 1.0 / r.sensitivity_peak.value);
  const lti::DiskMargin& dm = r.disk_margin;
  auto dbs = [](double v) { return std::isfinite(v) ? fmt::format("{:+.3f}", v) : std::string(v < 0 ? "-inf" : "+inf"); };
  s += fmt::format("  disk       alpha {:.4f} (skew {:g}): gain {} .. {} dB with phase +-{:.3f} deg at {}\n", dm.alpha, dm.skew,
                   dbs(dm.gm_lo_db), dbs(dm.gm_hi_db), dm.pm_deg, fq(dm.w_rad_s / (2.0 * M_PI)));
  for (const auto& n : r.notes) s += "  note: " + n + "\n";
  return s;
}

void write_pz_csv(const std::string& path, const analysis::AnalysisResult& r) {
  CsvTable t({"system", "kind", "re", "im", "radius", "s_re", "s_im", "wn_hz", "zeta"});
  auto rows = [&](const char* sys, const char* kind, const std::vector<analysis::Root>& v) {
    for (const auto& q : v)
      t.add_row({std::string(sys), std::string(kind), q.v.real(), q.v.imag(), q.radius, q.s.real(), q.s.imag(), q.wn_hz, q.zeta});
  };
  rows("plant", "pole", r.plant_poles);
  rows("plant", "zero", r.plant_zeros);
  rows("controller", "pole", r.controller_poles);
  rows("controller", "zero", r.controller_zeros);
  rows("closed_loop", "pole", r.poles);
  rows("closed_loop", "zero", r.zeros);
  t.write(path);
}

void write_step_csv(const std::string& path, const analysis::AnalysisResult& r) {
  CsvTable t({"t_s", "y"});
  for (std::size_t i = 0; i < r.step.t.size(); ++i) t.add_row({r.step.t[i], r.step.y[i]});
  t.write(path);
}

void write_root_locus_csv(const std::string& path, const analysis::AnalysisResult& r) {
  CsvTable t({"gain", "re", "im"});
  for (const auto& p : r.root_locus)
    for (const auto& z : p.poles) t.add_row({p.gain, z.real(), z.imag()});
  t.write(path);
}

void plot_analysis(const std::string& dir, const std::string& bode, const std::string& pz, const std::string& step,
                   const analysis::AnalysisResult& r, const std::string& title) {
  namespace fs = std::filesystem;
  const bool disc = r.options.loop.domain == lti::Domain::discrete;
  std::string b =
      "set datafile separator ','\nset logscale x\nset grid\nset key outside right\n"
      "set multiplot layout 2,1 title '" + title + " - Bode'\n"
      "set ylabel 'magnitude [dB]'\nset yrange [-60:40]\n"
      "plot '" + bode + "' every ::1 using 1:2 with lines dt 2 title 'G(s)', '' every ::1 using 1:4 with lines title 'G', "
      "'' every ::1 using 1:6 with lines title 'C', '' every ::1 using 1:8 with lines lw 2 title 'L', "
      "'' every ::1 using 1:10 with lines title 'T', '' every ::1 using 1:12 with lines title 'S', 0 with lines lc 'black' notitle\n"
      "set xlabel 'frequency [Hz]'\nset ylabel 'phase [deg]'\nset autoscale y\n"
      "plot '' every ::1 using 1:3 with lines dt 2 title 'G(s)', '' every ::1 using 1:5 with lines title 'G', "
      "'' every ::1 using 1:9 with lines lw 2 title 'L', '' every ::1 using 1:11 with lines title 'T', -180 with lines lc 'black' notitle\n"
      "unset multiplot\n";
  draw_png((fs::path(dir) / "bode.png").string(), 1200, 900, b);
  std::string p = "set datafile separator ','\nset grid\nset size ratio -1\nset key outside right\n"
                  "set title '" + title + " - poles (x) and zeros (o)'\n";
  if (disc) p += "set parametric\nset trange [0:2*pi]\nset xrange [-1.1:1.1]\nset yrange [-1.1:1.1]\nset xlabel 'Re z'\nset ylabel 'Im z'\n";
  else p += "set xlabel 'Re s [rad/s]'\nset ylabel 'Im s [rad/s]'\n";
  const int re = disc ? 3 : 6, im = disc ? 4 : 7;
  auto sel = [&](const char* sys, const char* kind) {
    return fmt::format("'{}' every ::1 using (strcol(1) eq '{}' && strcol(2) eq '{}' ? ${} : NaN):{}", pz, sys, kind, re, im);
  };
  p += "plot ";
  if (disc) p += "cos(t),sin(t) with lines lc 'gray' title 'unit circle', ";
  p += sel("closed_loop", "pole") + " with points pt 2 ps 2 lw 2 title 'closed-loop poles', " +
       sel("closed_loop", "zero") + " with points pt 6 ps 2 title 'closed-loop zeros', " + sel("plant", "pole") +
       " with points pt 1 ps 1.5 title 'plant poles', " + sel("controller", "pole") +
       " with points pt 12 ps 1.5 title 'controller poles'\n";
  draw_png((fs::path(dir) / "pz.png").string(), 1000, 800, p);
  std::string s = "set datafile separator ','\nset grid\nset xlabel 'time [ms]'\nset ylabel 'y / r'\n"
                  "set title '" + title + " - closed-loop step response'\n"
                  "plot '" + step + "' every ::1 using ($1*1e3):2 with " + (disc ? "steps" : "lines") + " lw 2 title 'y', " +
                  fmt::format("{:.6g}", std::isfinite(r.step.final_value) ? r.step.final_value : 1.0) +
                  " with lines dt 2 title 'final value'\n";
  draw_png((fs::path(dir) / "step.png").string(), 1000, 600, s);
}

}  // namespace piezo::io
