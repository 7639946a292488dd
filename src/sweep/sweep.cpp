#include "sweep/sweep.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <stdexcept>

#include <fmt/format.h>

#include "analysis/loop_evaluator.hpp"
#include "batch/batch.hpp"
#include "sim/simulator.hpp"
#include "units/quantity.hpp"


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
    // The variant's plant is modelled and discretised once, then its controller evaluated.
    analysis::LoopEvaluator ev(cfg.scenario, cfg.analysis.loop, cfg.analysis.report);
    const analysis::LoopSummary& s = ev.evaluate(cfg.scenario.controller);
    row.stable = s.stable;
    row.max_pole_radius = s.max_pole_radius;
    double best = -1.0;
    for (const auto& p : ev.poles()) {
      if (std::abs(p.v) > best) {
        best = std::abs(p.v);
        row.max_pole_freq_hz = p.wn_hz;
      }
      if (opt.keep_poles) row.poles.push_back(p.v);
    }
    if (s.has_dominant) {
      row.dominant_wn_hz = s.dominant.wn_hz;
      row.dominant_zeta = s.dominant.zeta;
    }
    row.gm_db = s.gm.value;
    row.pm_deg = s.pm.value;
    row.ms = s.sensitivity_peak.value;
    row.disk_alpha = s.disk_margin.alpha;
    if (s.stable && s.step_bounded) {
      row.rise_s = s.step.rise;
      row.overshoot_pct = s.step.overshoot_pct;
      row.undershoot_pct = s.step.undershoot_pct;
      row.settling_s = s.step.settling;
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
        row.cosim_i_amp_peak_a = m.i_amp_peak.value_or(NAN);
        row.cosim_i_branch_peak_a = m.i_branch_peak.value_or(NAN);
        row.cosim_energy_branch_j = m.energy_branch.value_or(NAN);
        row.cosim_t_discharge_s = m.t_discharge.value_or(NAN);
      }
    } catch (const std::exception& e) {
      row.cosim_status = "error";
      row.error = e.what();
    }
  }
  return row;
}

namespace {
// The row of an index whose evaluation threw past evaluate_row (it reports its own failures).
void fill_failed(const Plan& plan, Row& row, std::size_t index, std::string error) {
  const std::size_t per = plan.variants();
  row.index = index;
  row.controller = per ? index / per : 0;
  row.variant = plan.variant(per ? index % per : 0);
  row.error = std::move(error);
}

std::string bytes_text(double b) {
  return b < 1024.0 * 1024 * 1024 ? fmt::format("{:.3g} MiB", b / (1024.0 * 1024))
                                  : fmt::format("{:.3g} GiB", b / (1024.0 * 1024 * 1024));
}
}  // namespace

std::size_t memory_estimate(const Plan& plan, const Options& opt, bool keep_rows) {
  const std::size_t total = plan.size();
  const std::size_t first = std::min(opt.first, total), last = std::max(first, std::min(opt.last, total));
  const double rows = static_cast<double>(last - first);
  // A row: the struct, its values, its poles (the loop order is below 64) and an error message.
  const double np = static_cast<double>(plan.params.size());
  const double row = static_cast<double>(sizeof(Row)) + 8.0 * np + (opt.keep_poles ? 64.0 * sizeof(lti::Complex) : 0.0) + 160.0;
  double bytes = (keep_rows ? rows : std::min(rows, static_cast<double>(kStreamWindow))) * row;
  // The summary's record per row (sensitivity), and the window's outcome slots (row + error).
  if (plan.mode == Mode::sensitivity) bytes += rows * 96.0;
  bytes += static_cast<double>(kStreamWindow) * 64.0;
  // Each thread: plant model, discretisation, evaluator (small matrices), and with --cosim the
  // trace of one run (rows x columns x 8 bytes, bounded by SimOptions::kMaxTraceBytes).
  const int threads = opt.threads > 0 ? opt.threads : batch::available_threads();
  double per_thread = 4.0 * 1024 * 1024;  // measured: under 1 MiB for a lumped loop
  if (opt.cosim && !plan.controllers.empty()) per_thread += 40.0 * 8.0 * 1e5;  // a typical trace; validate() bounds the worst
  bytes += per_thread * std::min<double>(threads, std::max(rows, 1.0));
  return static_cast<std::size_t>(std::min(bytes, 1e18));
}

void check_memory(const Plan& plan, const Options& opt, bool keep_rows) {
  const double need = static_cast<double>(memory_estimate(plan, opt, keep_rows));
  if (need > static_cast<double>(kMemoryBound))
    throw std::invalid_argument(fmt::format(
        "the {} of {} rows needs about {} of memory, more than the bound of {}{}", to_string(plan.mode), plan.size(),
        bytes_text(need), bytes_text(static_cast<double>(kMemoryBound)),
        keep_rows ? " (the rows are held; stream them with run_streaming)" : "; use fewer threads or fewer variants"));
}

std::pair<std::size_t, std::size_t> run_streaming(const Plan& plan, const Config& base, const Options& opt,
                                                  const RowSink& sink) {
  check_memory(plan, opt, false);
  const std::size_t total = plan.size();
  const std::size_t first = std::min(opt.first, total), last = std::max(first, std::min(opt.last, total));
  batch::RunOptions ro;
  ro.threads = opt.threads;
  const std::size_t n = last - first;
  for (std::size_t at = first; at < last; at += kStreamWindow) {
    const std::size_t end = std::min(last, at + kStreamWindow);
    if (opt.progress) ro.progress = [&, at](std::size_t done, std::size_t) { opt.progress(at - first + done, n); };
    auto outcomes = batch::run<Row>(batch::IndexRange{at, end},
                                    [&](std::size_t i) { return evaluate_row(plan, base, i, opt); }, ro);
    for (auto& o : outcomes) {
      if (!o.ok()) fill_failed(plan, o.row, o.index, std::move(o.error));
      sink(std::move(o.row));
    }
  }
  return {first, last};
}

Result run(const Plan& plan, const Config& base, const Options& opt) {
  check_memory(plan, opt, true);
  Result res;
  res.total = plan.size();
  res.first = std::min(opt.first, res.total);
  res.last = std::max(res.first, std::min(opt.last, res.total));
  batch::RunOptions ro;
  ro.threads = opt.threads;
  ro.progress = opt.progress;
  // Rows are stored by index: the bytes do not depend on the thread count.
  auto outcomes = batch::run<Row>(batch::IndexRange{res.first, res.last},
                                  [&](std::size_t i) { return evaluate_row(plan, base, i, opt); }, ro);
  res.rows.reserve(outcomes.size());
  for (auto& o : outcomes) {
    if (!o.ok()) fill_failed(plan, o.row, o.index, std::move(o.error));  // evaluate_row reports its own failures
    res.rows.push_back(std::move(o.row));
  }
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
    throw std::invalid_argument(fmt::format("shard '{}': expected I/N with 1 <= I <= N, e.g. 3/8", shard));
  // Shard I of N (1-based, as Slurm array task ids) is batch shard I-1 of N.
  const batch::IndexRange r = batch::shard_range(total, static_cast<int>(i - 1), static_cast<int>(n));
  return {r.begin, r.end};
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
  i.branches = plan.branches;
  return i;
}

std::vector<std::string> summary(const RunInfo& info, const std::vector<Row>& rows) {
  SummaryBuilder b(info);
  for (const auto& r : rows) b.add(r);
  return b.lines();
}

void SummaryBuilder::add(const Row& r) {
  const bool ok = r.error.empty() && r.stable;
  if (info_.mode != Mode::sensitivity) {
    if (counts_.size() <= r.controller) counts_.resize(r.controller + 1, {0, 0});
    counts_[r.controller].second++;
    if (ok) counts_[r.controller].first++;
    return;
  }
  slim_.push_back({r.controller, r.variant.param, r.variant.factor, r.max_pole_radius, r.max_pole_freq_hz, ok,
                   ok ? std::string() : r.error});
}

std::vector<std::string> SummaryBuilder::lines() const {
  const RunInfo& plan = info_;
  std::vector<std::string> out;
  if (plan.mode != Mode::sensitivity) {
    for (std::size_t c = 0; c < counts_.size(); ++c) {
      const auto& n = counts_[c];
      if (n.second == 0) continue;
      out.push_back(fmt::format("{}: stable in {} of {} variants ({:.1f} %)", plan.controllers[c], n.first, n.second,
                                100.0 * static_cast<double>(n.first) / static_cast<double>(n.second)));
    }
    return out;
  }
  using R = Slim;
  // Sensitivity: group rows by controller and parameter, in factor order.
  std::map<std::pair<std::size_t, int>, std::vector<const R*>> groups;
  for (const auto& r : slim_) groups[{r.controller, r.param}].push_back(&r);
  for (auto& [key, g] : groups) {
    std::stable_sort(g.begin(), g.end(), [](const R* a, const R* b) { return a->factor < b->factor; });
    const std::string& name = plan.controllers[key.first];
    const std::string pname = plan.params[static_cast<std::size_t>(key.second)];
    const std::string shortname = pname.rfind("actuator.", 0) == 0 ? pname.substr(9) : pname;
    std::string s = fmt::format("{}, {}: ", name, shortname);
    auto ok = [](const R* r) { return r->ok; };
    // Stable intervals of factors.
    std::vector<std::pair<double, double>> spans;
    for (std::size_t i = 0; i < g.size(); ++i) {
      if (!ok(g[i])) continue;
      std::size_t j = i;
      while (j + 1 < g.size() && ok(g[j + 1])) ++j;
      spans.emplace_back(g[i]->factor, g[j]->factor);
      i = j;
    }
    if (spans.empty()) {
      s += fmt::format("unstable for every {}/{}0 from {:g} to {:g}", shortname, shortname, g.front()->factor,
                       g.back()->factor);
    } else if (spans.size() == 1 && spans[0].first == g.front()->factor &&
               spans[0].second == g.back()->factor) {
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
      const R* above = nullptr;
      const R* below = nullptr;
      for (const R* r : g)
        if (!ok(r) && r->factor > 1.0 && !above) above = r;
      for (auto it = g.rbegin(); it != g.rend(); ++it)
        if (!ok(*it) && (*it)->factor < 1.0 && !below) below = *it;
      auto describe = [&](const R* r, const char* fmt_text) {
        std::string t = fmt::format(fmt::runtime(fmt_text), r->factor);
        if (!r->error.empty()) t += fmt::format(" ({})", r->error);
        else if (std::isfinite(r->freq_hz))
          t += fmt::format(" (pole |z| = {:.4f} at {})", r->radius, units::format(r->freq_hz, "Hz"));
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
