#include "io/metrics_json.hpp"

#include <array>
#include <cmath>

namespace piezo::io {

nlohmann::json finite_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }


using nlohmann::json;
using metrics::MoveMetrics;

namespace {
struct Field {
  const char* key;
  double MoveMetrics::*member;
};

// The order of the flat form; JSON objects sort their keys.
constexpr std::array<Field, 15> kFields{{{"t_start_s", &MoveMetrics::t_start},
                                         {"x_start_m", &MoveMetrics::x_start},
                                         {"x_end_m", &MoveMetrics::x_end},
                                         {"t_sw_s", &MoveMetrics::t_sw},
                                         {"t_sw_from_ref_s", &MoveMetrics::t_sw_from_ref},
                                         {"rise_s", &MoveMetrics::rise},
                                         {"overshoot_pct", &MoveMetrics::overshoot_pct},
                                         {"undershoot_pct", &MoveMetrics::undershoot_pct},
                                         {"t_peak_s", &MoveMetrics::t_peak},
                                         {"settling_s", &MoveMetrics::settling},
                                         {"steady_state_error_m", &MoveMetrics::ss_error},
                                         {"i_peak_a", &MoveMetrics::i_peak},
                                         {"p_peak_w", &MoveMetrics::p_peak},
                                         {"energy_j", &MoveMetrics::energy},
                                         {"r_damp_loss_j", &MoveMetrics::r_loss}}};

}  // namespace

json to_json(const MoveMetrics& m) {
  json o = json::object();
  for (const auto& f : kFields) o[f.key] = finite_or_null(m.*f.member);
  if (m.hcb_i_peak) o["hcb"] = {{"i_peak_a", *m.hcb_i_peak}, {"energy_j", *m.hcb_energy}};
  // Ch. 7.3: the currents and the branch energy with discharge branches only; t_discharge_s with
  // branches and on every release of a simulated run (null when |Vc| never falls to 2 %).
  if (m.i_amp_peak) o["i_amp_peak_a"] = finite_or_null(*m.i_amp_peak);
  if (m.i_branch_peak) o["i_branch_peak_a"] = finite_or_null(*m.i_branch_peak);
  if (m.energy_branch) o["energy_branch_j"] = finite_or_null(*m.energy_branch);
  if (m.t_discharge) o["t_discharge_s"] = finite_or_null(*m.t_discharge);
  return o;
}

json to_json(const MoveMetrics& m, std::initializer_list<std::string_view> keys) {
  json o = json::object();
  for (const auto& f : kFields)
    for (const std::string_view k : keys)
      if (k == f.key) o[f.key] = finite_or_null(m.*f.member);
  return o;
}

std::vector<std::string> move_metrics_columns(std::string_view prefix) {
  std::vector<std::string> c;
  c.reserve(kFields.size() + 2);
  for (const auto& f : kFields) c.push_back(std::string(prefix) + f.key);
  c.push_back(std::string(prefix) + "hcb_i_peak_a");
  c.push_back(std::string(prefix) + "hcb_energy_j");
  return c;
}

std::vector<double> move_metrics_values(const MoveMetrics& m) {
  std::vector<double> v;
  v.reserve(kFields.size() + 2);
  for (const auto& f : kFields) v.push_back(m.*f.member);
  v.push_back(m.hcb_i_peak.value_or(NAN));
  v.push_back(m.hcb_energy.value_or(NAN));
  return v;
}

nlohmann::json to_json(const solvers::Resolved& r) { return {{"given", r.given}, {"used", r.used}}; }

}  // namespace piezo::io
