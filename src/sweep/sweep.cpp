#include "sweep/sweep.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <stdexcept>

#include <fmt/format.h>

#include "analysis/loop_analysis.hpp"
#include "sim/simulator.hpp"
#include "units/quantity.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace piezo::sweep {

Row evaluate_row(const Plan& plan, const Config& base, std::size_t index, const Options& opt) {
  Row row;
  row.index = index;
  const std::size_t per = plan.variants();
  row.controller = per ? index / per : 0;
  row.variant = plan.variant(per ? index % per : 0);
  Config cfg;
  row.error = make_variant(plan, base, row.controller, row.variant, cfg);
  if (!row.error.empty()) return row;
  try {
    analysis::AnalysisOptions ao = cfg.analysis;
    ao.report.bode_points = 0;
    ao.report.root_locus = false;
    const analysis::AnalysisResult r = analysis::analyze(cfg.scenario, ao);
    row.stable = r.stable;
    row.max_pole_radius = r.max_pole_radius;
    double best = -1.0;
    for (const auto& p : r.poles) {
      if (std::abs(p.v) > best) {
        best = std::abs(p.v);
        row.max_pole_freq_hz = p.wn_hz;
      }
      if (opt.keep_poles) row.poles.push_back(p.v);
    }
    if (r.dominant >= 0) {
      row.dominant_wn_hz = r.poles[static_cast<std::size_t>(r.dominant)].wn_hz;
      row.dominant_zeta = r.poles[static_cast<std::size_t>(r.dominant)].zeta;
    }
    row.gm_db = r.margins.gm.value;
    row.pm_deg = r.margins.pm.value;
    row.ms = r.sensitivity_peak.value;
    if (r.stable && r.step.bounded) {
      row.rise_s = r.step.m.rise;
      row.overshoot_pct = r.step.m.overshoot_pct;
      row.undershoot_pct = r.step.m.undershoot_pct;
      row.settling_s = r.step.m.settling;
    }
  } catch (const std::exception& e) {
    row.error = e.what();
    return row;
  }
  if (opt.cosim) {
    try {
      const sim::SimResult s = sim::simulate(cfg.scenario, cfg.sim);
      row.cosim_status = s.status == sim::Status::ok ? "ok" : "diverged";
      if (!s.metrics.empty()) {
        const auto& m = s.metrics.back();
        row.cosim_t_sw_s = m.t_sw;
        row.cosim_overshoot_pct = m.overshoot_pct;
        row.cosim_undershoot_pct = m.undershoot_pct;
        row.cosim_settling_s = m.settling;
        row.cosim_i_peak_a = m.i_peak;
      }
    } catch (const std::exception& e) {
      row.cosim_status = "error";
      row.error = e.what();
    }
  }
  return row;
}

Result run(const Plan& plan, const Config& base, const Options& opt) {
  Result res;
  res.total = plan.size();
  res.first = std::min(opt.first, res.total);
  res.last = std::min(opt.last, res.total);
  if (res.last < res.first) res.last = res.first;
  const std::size_t n = res.last - res.first;
  res.rows.resize(n);
  std::atomic<std::size_t> done{0};
  const long long count = static_cast<long long>(n);
#ifdef _OPENMP
  const int threads = opt.threads > 0 ? opt.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 8) num_threads(threads)
#endif
  for (long long k = 0; k < count; ++k) {
    const std::size_t i = static_cast<std::size_t>(k);
    res.rows[i] = evaluate_row(plan, base, res.first + i, opt);
    const std::size_t d = ++done;
#ifdef _OPENMP
    if (opt.progress && omp_get_thread_num() == 0) opt.progress(d, n);
#else
    if (opt.progress) opt.progress(d, n);
#endif
  }
  if (opt.progress) opt.progress(n, n);
  return res;
}

std::pair<std::size_t, std::size_t> shard_rows(const std::string& shard, std::size_t total) {
  const auto slash = shard.find('/');
  auto whole = [&](const std::string& t) -> long {
    char* end = nullptr;
    const long v = std::strtol(t.c_str(), &end, 10);
    if (t.empty() || *end != '\0') return -1;
    return v;
  };
  const long i = slash == std::string::npos ? -1 : whole(shard.substr(0, slash));
  const long n = slash == std::string::npos ? -1 : whole(shard.substr(slash + 1));
  if (n < 1 || n > 1000000 || i < 1 || i > n)
    throw std::invalid_argument(fmt::format("--shard '{}': expected I/N with 1 <= I <= N, e.g. 3/8", shard));
  // Shard I of N gets rows [floor((I-1) total / N), floor(I total / N)).
  const auto lo = static_cast<std::size_t>((static_cast<std::uint64_t>(i - 1) * total) / static_cast<unsigned long>(n));
  const auto hi = static_cast<std::size_t>((static_cast<std::uint64_t>(i) * total) / static_cast<unsigned long>(n));
  return {lo, hi};
}

RunInfo run_info(const Plan& plan, const Config& base, bool cosim) {
  RunInfo i;
  i.mode = plan.mode;
  for (const auto& p : plan.params) {
    i.params.push_back(p.path());
    i.units.push_back(p.info().unit);
  }
  i.nominal = plan.nominal;
  for (const auto& c : plan.controllers) i.controllers.push_back(c.name);
  i.config = base.scenario.name;
  i.fingerprint = plan.fingerprint(base);
  i.total = plan.size();
  i.cosim = cosim;
  return i;
}

std::vector<std::string> summary(const RunInfo& plan, const std::vector<Row>& rows) {
  std::vector<std::string> out;
  if (plan.mode != Mode::sensitivity) {
    std::map<std::size_t, std::pair<std::size_t, std::size_t>> counts;  // controller -> (stable, total)
    for (const auto& r : rows) {
      auto& c = counts[r.controller];
      c.second++;
      if (r.error.empty() && r.stable) c.first++;
    }
    for (const auto& [c, n] : counts)
      out.push_back(fmt::format("{}: stable in {} of {} variants ({:.1f} %)", plan.controllers[c], n.first, n.second,
                                100.0 * static_cast<double>(n.first) / static_cast<double>(n.second)));
    return out;
  }
  // Sensitivity: group rows by controller and parameter, in factor order.
  std::map<std::pair<std::size_t, int>, std::vector<const Row*>> groups;
  for (const auto& r : rows) groups[{r.controller, r.variant.param}].push_back(&r);
  for (auto& [key, g] : groups) {
    std::sort(g.begin(), g.end(), [](const Row* a, const Row* b) { return a->variant.factor < b->variant.factor; });
    const std::string& name = plan.controllers[key.first];
    const std::string pname = plan.params[static_cast<std::size_t>(key.second)];
    const std::string shortname = pname.rfind("actuator.", 0) == 0 ? pname.substr(9) : pname;
    std::string s = fmt::format("{}, {}: ", name, shortname);
    auto ok = [](const Row* r) { return r->error.empty() && r->stable; };
    // Stable intervals of factors.
    std::vector<std::pair<double, double>> spans;
    for (std::size_t i = 0; i < g.size(); ++i) {
      if (!ok(g[i])) continue;
      std::size_t j = i;
      while (j + 1 < g.size() && ok(g[j + 1])) ++j;
      spans.emplace_back(g[i]->variant.factor, g[j]->variant.factor);
      i = j;
    }
    if (spans.empty()) {
      s += fmt::format("unstable for every {}/{}0 from {:g} to {:g}", shortname, shortname, g.front()->variant.factor,
                       g.back()->variant.factor);
    } else if (spans.size() == 1 && spans[0].first == g.front()->variant.factor &&
               spans[0].second == g.back()->variant.factor) {
      s += fmt::format("stable for {:g} <= {}/{}0 <= {:g} (the whole range)", spans[0].first, shortname, shortname,
                       spans[0].second);
    } else {
      std::string parts;
      for (const auto& [a, b] : spans)
        parts += (parts.empty() ? "" : " and ") +
                 (a == b ? fmt::format("{}/{}0 = {:g}", shortname, shortname, a)
                         : fmt::format("{:g} <= {}/{}0 <= {:g}", a, shortname, shortname, b));
      s += "stable for " + parts;
      // First unstable factor on each side of nominal (1).
      const Row* above = nullptr;
      const Row* below = nullptr;
      for (const Row* r : g)
        if (!ok(r) && r->variant.factor > 1.0 && !above) above = r;
      for (auto it = g.rbegin(); it != g.rend(); ++it)
        if (!ok(*it) && (*it)->variant.factor < 1.0 && !below) below = *it;
      auto describe = [&](const Row* r, const char* fmt_text) {
        std::string t = fmt::format(fmt::runtime(fmt_text), r->variant.factor);
        if (!r->error.empty()) t += fmt::format(" ({})", r->error);
        else if (std::isfinite(r->max_pole_freq_hz))
          t += fmt::format(" (pole |z| = {:.4f} at {})", r->max_pole_radius, units::format(r->max_pole_freq_hz, "Hz"));
        return t;
      };
      if (below) s += describe(below, "; unstable at {:g} and below");
      if (above) s += describe(above, "; unstable from {:g}");
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace piezo::sweep
