// A simulated run written as the scope set-up of ch. 3.2 records it.
#include "io/scope_export.hpp"

#include <algorithm>
#include <stdexcept>

#include <fmt/format.h>

#include "units/quantity.hpp"

namespace piezo::io {

std::vector<int> ScopeExportOptions::channels() const {
  return with_ch1 ? std::vector<int>{1, 2, 3, 4} : std::vector<int>{2, 3, 4};
}

std::vector<std::string> ScopeExportOptions::file_names() const { return scope::export_file_names(format, name, channels()); }

std::vector<scope::ExportFile> scope_export(const sim::SimResult& r, const ScopeExportOptions& o, std::string& note) {
  const auto& tr = r.trace;
  const double trigger = r.moves.empty() ? 0.0 : r.moves.back().t_start;
  std::size_t b = tr.size(), e = 0;
  for (std::size_t k = 0; k < tr.size(); ++k) {
    const double tt = tr.t[k] - trigger;
    if ((o.t0 && tt < *o.t0 - 1e-12) || (o.t1 && tt > *o.t1 + 1e-12)) continue;
    b = std::min(b, k);
    e = k + 1;
  }
  if (e < b + 2) throw std::invalid_argument("scope window holds fewer than two samples of the run");
  std::vector<double> t;
  for (std::size_t k = b; k < e; ++k) t.push_back(tr.t[k] - trigger);
  auto cut = [&](const std::vector<double>& v) {
    return std::vector<double>(v.begin() + static_cast<std::ptrdiff_t>(b), v.begin() + static_cast<std::ptrdiff_t>(e));
  };
  std::vector<scope::AnalogChannel> ch;
  if (o.with_ch1) ch.push_back({1, "V", cut(tr.v_dac)});
  ch.push_back({2, "V", cut(tr.v_amp)});
  ch.push_back({3, "V", cut(tr.v_sensor)});
  ch.push_back({4, "A", cut(tr.i)});
  const scope::Recording rec = scope::record(t, ch, o.settings);
  const char* what[] = {"", "amplifier input", "amplifier output V_in", "sensor output", "current"};
  note = fmt::format("scope export ({}, {} samples of {}, trigger at {} of the run):", scope::format_name(o.format), t.size(),
                     units::format(rec.sample_interval, "s"), units::format(trigger, "s"));
  for (const auto& c : rec.channels)
    note += fmt::format("\n  CH{} {}: {}/div, offset {}, LSB {}{}", c.number, what[c.number], units::format(c.per_division, c.unit),
                        units::format(c.offset, c.unit), units::format(c.lsb, c.unit),
                        c.clipped ? fmt::format(", {} samples clipped", c.clipped) : "");
  return scope::render(rec, o.format, o.name);
}

}  // namespace piezo::io
