#include "tune/problem.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "batch/batch.hpp"
#include "batch/random.hpp"
#include "solvers/nlopt_driver.hpp"

namespace piezo::tune::detail {

namespace {
constexpr double kInfinity = std::numeric_limits<double>::infinity();
double or_inf(double v) { return std::isnan(v) ? kInfinity : v; }

LoopNumbers numbers_of(const analysis::LoopSummary& s) {
  LoopNumbers n;
  n.stable = s.stable;
  n.max_pole_radius = s.max_pole_radius;
  n.gm_db = or_inf(s.gm.value);
  n.pm_deg = or_inf(s.pm.value);
  n.bandwidth_hz = or_inf(s.bandwidth_hz);
  n.peak_s_db = 20.0 * std::log10(s.sensitivity_peak.value);
  n.disk_alpha = std::isnan(s.disk_margin.alpha) ? 0.0 : s.disk_margin.alpha;
  if (s.step_bounded) n.step = s.step;
  n.has_move = s.has_move && s.move_bounded;
  if (n.has_move) n.move = s.move;
  return n;
}

void worst_into(metrics::MoveMetrics& w, const metrics::MoveMetrics& m) {
  auto mx = [](double& a, double b) { a = std::max(or_inf(a), or_inf(b)); };
  mx(w.rise, m.rise);
  mx(w.t_sw, m.t_sw);
  mx(w.settling, m.settling);
  w.overshoot_pct = std::max(w.overshoot_pct, m.overshoot_pct);
  w.undershoot_pct = std::max(w.undershoot_pct, m.undershoot_pct);
}

void worst_into(LoopNumbers& w, const LoopNumbers& n) {
  w.stable = w.stable && n.stable;
  w.max_pole_radius = std::max(w.max_pole_radius, n.max_pole_radius);
  w.gm_db = std::min(w.gm_db, n.gm_db);
  w.pm_deg = std::min(w.pm_deg, n.pm_deg);
  w.bandwidth_hz = std::min(w.bandwidth_hz, n.bandwidth_hz);
  w.peak_s_db = std::max(w.peak_s_db, n.peak_s_db);
  w.disk_alpha = std::min(w.disk_alpha, n.disk_alpha);
  worst_into(w.step, n.step);
  w.has_move = w.has_move && n.has_move;
  worst_into(w.move, n.move);
}

/// The settling time of p = (y - y0)/(y1 - y0) with the crossing into the band interpolated
/// between the last sample outside and the next one: continuous in the design parameters where
/// the metrics module's value (the last sample outside) steps by whole samples. Used only to
/// steer the optimiser; reported values are the metrics module's.
double smooth_settling(std::span<const double> t, std::span<const double> y, double t0, double y0, double y1,
                       double band) {
  const double span = y1 - y0;
  if (t.empty() || span == 0 || !std::isfinite(span)) return kInfinity;
  double next = -1.0;
  for (std::size_t k = t.size(); k-- > 0;) {
    if (t[k] < t0) break;
    const double d = std::fabs((y[k] - y0) / span - 1.0) - band;
    if (d > 0) {
      if (k + 1 == t.size()) return kInfinity;
      return t[k] + (t[k + 1] - t[k]) * d / (d - next) - t0;
    }
    next = d;
  }
  return 0.0;
}

double metric_of(const metrics::MoveMetrics& m, Quantity q) {
  switch (q) {
    case Quantity::rise: return or_inf(m.rise);
    case Quantity::t_sw: return or_inf(m.t_sw);
    case Quantity::settling: return or_inf(m.settling);
    case Quantity::overshoot: return m.overshoot_pct;
    case Quantity::undershoot: return m.undershoot_pct;
    default: return NAN;
  }
}
}  // namespace

}  // namespace piezo::tune::detail

namespace piezo::tune {
double value_of(const LoopNumbers& n, Quantity q, Response r) {
  if (time_domain(q) && r == Response::reference && !n.has_move) return NAN;
  const metrics::MoveMetrics& m = r == Response::step ? n.step : n.move;
  switch (q) {
    case Quantity::gm: return n.gm_db;
    case Quantity::pm: return n.pm_deg;
    case Quantity::bandwidth: return n.bandwidth_hz;
    case Quantity::peak_s: return n.peak_s_db;
    case Quantity::disk_alpha: return n.disk_alpha;
    default: return detail::metric_of(m, q);
  }
}
}  // namespace piezo::tune

namespace piezo::tune::detail {

// ---------------------------------------------------------------------------------------------
// The box

Box make_box(const Config& cfg, const std::vector<RobustRange>& ranges) {
  Box b;
  for (const auto& r : ranges) {
    b.params.push_back(config::param(cfg, r.name));
    const double nom = b.params.back().get(cfg);
    b.nominal.push_back(nom);
    b.lo.push_back(r.relative ? r.lo * nom : r.lo);
    b.hi.push_back(r.relative ? r.hi * nom : r.hi);
  }
  return b;
}

Config config_at(const Config& cfg, const Box& box, const std::vector<double>& values) {
  Config c = cfg;
  for (std::size_t j = 0; j < box.params.size(); ++j)
    if (values[j] != box.nominal[j]) box.params[j].set(c, values[j]);
  return c;
}

std::unique_ptr<analysis::LoopEvaluator> evaluator_at(const Config& cfg, const Box& box,
                                                      const std::vector<double>& values) {
  const Config c = config_at(cfg, box, values);
  return std::make_unique<analysis::LoopEvaluator>(c.scenario, c.analysis.loop, c.analysis.report);
}

std::vector<std::vector<double>> box_points(const Box& b, int interior, std::uint64_t seed) {
  const std::size_t n = b.params.size();
  std::vector<std::vector<double>> pts;
  if (n == 0) return pts;
  auto level = [&](std::size_t j, int k) { return k == 0 ? b.lo[j] : k == 2 ? b.hi[j] : 0.5 * (b.lo[j] + b.hi[j]); };
  if (n <= 3) {
    std::size_t total = 1;
    for (std::size_t j = 0; j < n; ++j) total *= 3;
    for (std::size_t i = 0; i < total; ++i) {
      std::vector<double> v(n);
      std::size_t r = i;
      for (std::size_t j = 0; j < n; ++j, r /= 3) v[j] = level(j, static_cast<int>(r % 3));
      pts.push_back(v);
    }
  } else {
    for (std::size_t i = 0; i < (std::size_t{1} << n); ++i) {
      std::vector<double> v(n);
      for (std::size_t j = 0; j < n; ++j) v[j] = (i >> j) & 1 ? b.hi[j] : b.lo[j];
      pts.push_back(v);
    }
    std::vector<double> centre(n);
    for (std::size_t j = 0; j < n; ++j) centre[j] = level(j, 1);
    pts.push_back(centre);
    for (std::size_t j = 0; j < n; ++j)
      for (int k : {0, 2}) {
        auto v = centre;
        v[j] = level(j, k);
        pts.push_back(v);
      }
  }
  for (int i = 0; i < interior; ++i) {
    batch::Rng rng(batch::derive_seed(seed, 1000 + static_cast<std::uint64_t>(i)));
    std::vector<double> v(n);
    for (std::size_t j = 0; j < n; ++j) v[j] = rng.uniform(b.lo[j], b.hi[j]);
    pts.push_back(v);
  }
  return pts;
}

// ---------------------------------------------------------------------------------------------
// Control effort (linear stage)

Effort effort_of(const Scenario& sc, std::span<const double> u, double Ts) {
  Effort f;
  if (u.empty()) return f;
  const chain::SignalChain& ch = sc.chain;
  const double R = sc.actuator.R + ch.amp.r_out, C = sc.actuator.C;
  const double a = R > 0 && C > 0 ? std::exp(-Ts / (R * C)) : 0.0;
  f.dac_lo = f.amp_lo = f.i_lo = kInfinity;
  f.dac_hi = f.amp_hi = f.i_hi = -kInfinity;
  double v_prev = NAN, i = 0.0;
  for (double uk : u) {
    const double cmd = ch.dac_command(uk);
    const double v = ch.amp.gain * ch.amp_input(cmd);
    f.dac_lo = std::min(f.dac_lo, cmd);
    f.dac_hi = std::max(f.dac_hi, cmd);
    f.amp_lo = std::min(f.amp_lo, v);
    f.amp_hi = std::max(f.amp_hi, v);
    if (!std::isnan(v_prev) && R > 0) i = i * a + (v - v_prev) / R;
    v_prev = v;
    f.i_lo = std::min(f.i_lo, i);
    f.i_hi = std::max(f.i_hi, i);
  }
  f.excess = -kInfinity;
  auto over = [&](double value, double limit, double range, const char* what) {
    if (!(range > 0) || !std::isfinite(limit)) return;
    const double x = (value - limit) / range;
    if (x > f.excess) f.excess = x, f.what = what;
  };
  if (ch.dac.conv.bits > 0) {
    const double span = ch.dac.conv.v_max - ch.dac.conv.v_min;
    over(f.dac_hi, ch.dac.conv.v_max, span, "the DAC ceiling");
    over(-f.dac_lo, -ch.dac.conv.v_min, span, "the DAC floor");
  }
  const double vspan = ch.amp.v_out_max - ch.amp.v_out_min;
  over(f.amp_hi, ch.amp.v_out_max, vspan, "the amplifier's voltage ceiling");
  over(-f.amp_lo, -ch.amp.v_out_min, vspan, "the amplifier's voltage floor");
  if (ch.amp.i_source_max > 0) over(f.i_hi, ch.amp.i_source_max, ch.amp.i_source_max, "the amplifier's source limit");
  if (ch.amp.i_sink_max > 0) over(-f.i_lo, ch.amp.i_sink_max, ch.amp.i_sink_max, "the amplifier's sink limit");
  if (!std::isfinite(f.excess)) f.excess = -1.0;
  return f;
}

// ---------------------------------------------------------------------------------------------
// The co-simulation of one sample

void CosimRunner::run(const control::Controller& C, bool early_stop) {
  sc.controller = C;
  lean.watch = nullptr;
  if (early_stop && limits.any()) {
    // The watch needs the move; the reference's last move is the one the lean run keeps.
    watch = metrics::MissWatch(lean.from, move_x0, move_x1, limits, sc.metrics);
    lean.watch = &watch;
  }
  try {
    sim::simulate(sc, opt, res, lean);
  } catch (const std::exception& e) {
    res.status = sim::Status::diverged;
    res.message = e.what();
    res.metrics.clear();
  }
}

std::string CosimRunner::status() const {
  switch (res.status) {
    case sim::Status::ok: return res.metrics.empty() ? "no move" : "ok";
    case sim::Status::diverged: return "diverged";
    case sim::Status::refused: return "refused";
    case sim::Status::stopped: return "stopped";
  }
  return "diverged";
}

std::unique_ptr<CosimRunner> make_runner(const Config& cfg_at_sample, const Spec& spec, const reference::Move& move) {
  auto r = std::make_unique<CosimRunner>();
  r->sc = cfg_at_sample.scenario;
  r->opt = cfg_at_sample.sim;
  // Exact propagation where nothing limits, CVODE where a limit or a switch acts.
  if (r->opt.integrator == sim::IntegratorKind::cvode || r->opt.integrator == sim::IntegratorKind::exact)
    r->opt.integrator = sim::IntegratorKind::auto_;
  r->lean.from = move.t_start;
  r->lean.cache = sim::make_run_cache();
  r->move_x0 = move.x_start;
  r->move_x1 = move.x_end;
  for (const auto& t : spec.targets) {
    switch (t.quantity) {
      case Quantity::rise: r->limits.rise = t.limit; break;
      case Quantity::t_sw: r->limits.t_sw = t.limit; break;
      case Quantity::overshoot: r->limits.overshoot_pct = t.limit; break;
      case Quantity::settling: r->limits.settling = t.limit; break;
      default: break;
    }
  }
  return r;
}

// ---------------------------------------------------------------------------------------------
// The problem

double target_value(const Eval& e, Quantity q, Response r) {
  if (time_domain(q) && e.cosim) return metric_of(e.cosim_worst, q);
  return value_of(e.worst, q, r);
}

Problem::Problem(const Config& cfg, const Options& opt, const Spec& spec, std::vector<Sample>& samples,
                 std::vector<Sample>& check, const Encoding& enc, Stage stage)
    : cfg_(cfg),
      spec_(spec),
      opt_(opt),
      samples_(samples),
      check_(check),
      enc_(enc),
      stage_(stage),
      design_(cfg.scenario.controller.design()) {}

const Eval& Problem::at(const double* u) {
  const unsigned n = enc_.dims();
  if (last_u_.size() == n && std::memcmp(last_u_.data(), u, n * sizeof(double)) == 0) return last_;
  last_u_.assign(u, u + n);
  enc_.decode(u, design_);
  last_ = evaluate(design_);
  ++candidates;
  track(last_u_, last_);
  if (opt_.progress && candidates % 64 == 0) opt_.progress(family_index, candidates, budget);
  return last_;
}

void Problem::loop_part(const control::Controller& C, Eval& e) {
  e.stable = true;
  double smooth = kInfinity;
  for (std::size_t i = 0; i < samples_.size(); ++i) {
    ++evaluations;
    const analysis::LoopSummary* sp = nullptr;
    try {
      sp = &samples_[i].ev->evaluate(C);
    } catch (const std::exception&) {  // a loop the evaluator cannot form: rejected
      e.stable = false;
      e.c[0] = 100.0;
      return;
    }
    const analysis::LoopSummary& s = *sp;
    const double r = std::isfinite(s.max_pole_radius) ? s.max_pole_radius : 10.0;
    e.radius = std::max(e.radius, r);
    if (!s.stable || r > opt_.max_pole_radius) {  // rejected, never scored
      e.stable = false;
      e.c[0] = 1.0 + 100.0 * std::max(0.0, r - opt_.max_pole_radius);
      return;
    }
    const LoopNumbers n = numbers_of(s);
    if (i == 0) e.nominal = e.worst = n;
    else worst_into(e.worst, n);
    analysis::LoopEvaluator& ev = *samples_[i].ev;
    if (i == 0 && stage_ == Stage::linear && opt_.effort_limits)
      e.effort = effort_of(cfg_.scenario, ev.move_u(), cfg_.scenario.controller.sample_time());
    if (spec_.objective == Quantity::settling) {
      const double band = ev.settling_band();
      const double st = spec_.response == Response::step
                            ? smooth_settling(ev.step_t(), ev.step_y(), 0.0, 0.0, s.final_value, band)
                            : smooth_settling(ev.move_t(), ev.move_y(), ev.reference_move().t_start,
                                              ev.reference_move().x_start, ev.reference_move().x_end, band);
      smooth = i == 0 ? st : std::max(smooth, st);
    }
  }
  // The co-simulation stage also keeps the robust check grid stable (stability only).
  if (stage_ == Stage::cosim)
    for (auto& s : check_) {
      ++evaluations;
      try {
        const analysis::LoopSummary& cs = s.ev->evaluate(C);
        const double r = std::isfinite(cs.max_pole_radius) ? cs.max_pole_radius : 10.0;
        e.radius = std::max(e.radius, r);
        if (!cs.stable || r > opt_.max_pole_radius) {
          e.stable = false;
          e.c[0] = 1.0 + 100.0 * std::max(0.0, r - opt_.max_pole_radius);
          return;
        }
      } catch (const std::exception&) {
        e.stable = false;
        e.c[0] = 100.0;
        return;
      }
    }
  e.score = smooth;
}

void Problem::cosim_part(const control::Controller& C, Eval& e, bool early_stop) {
  std::vector<std::string> errors;
  batch::RunOptions ro;
  ro.threads = samples_.size() > 1 ? opt_.threads : 1;
  batch::run_indices({0, samples_.size()}, ro, [&](std::size_t i) { samples_[i].cosim->run(C, early_stop); }, errors);
  cosim_runs += samples_.size();
  e.cosim = true;
  e.cosim_complete = true;
  e.cosim_status = "ok";
  for (std::size_t i = 0; i < samples_.size(); ++i) {
    const CosimRunner& r = *samples_[i].cosim;
    metrics::MoveMetrics m;
    if (r.ok()) {
      m = r.res.metrics.back();
    } else {
      e.cosim_complete = false;
      if (e.cosim_status == "ok") e.cosim_status = r.status();
      m.overshoot_pct = m.undershoot_pct = kInfinity;  // unknown: counts as missed
      if (r.res.status == sim::Status::stopped && !r.res.metrics.empty()) {
        // A run stopped at a missed limit: what it reached is a lower bound of the miss.
        const metrics::MoveMetrics& p = r.res.metrics.back();
        m.overshoot_pct = p.overshoot_pct;
        m.undershoot_pct = p.undershoot_pct;
        const std::string w = r.watch.which();
        if (w == "rise") m.rise = r.watch.bound();
        else if (w == "t_sw") m.t_sw = r.watch.bound();
        else if (w == "settling") m.settling = r.watch.bound();
        else if (w == "overshoot") m.overshoot_pct = r.watch.bound();
        if (w != "rise") m.rise = p.rise;
        if (w != "t_sw") m.t_sw = p.t_sw;
        if (w != "settling") m.settling = NAN;
        m.undershoot_pct = std::isfinite(p.undershoot_pct) ? p.undershoot_pct : kInfinity;
      }
    }
    if (i == 0) e.cosim_move = e.cosim_worst = m;
    else worst_into(e.cosim_worst, m);
  }
}

void Problem::constrain(Eval& e) const {
  e.c[0] = 100.0 * (e.radius - opt_.max_pole_radius);
  e.violation = 0.0;
  for (std::size_t k = 0; k < spec_.targets.size(); ++k) {
    const Target& t = spec_.targets[k];
    const double v = target_value(e, t.quantity, spec_.response);
    const double scale = std::fabs(t.limit) > 0 ? std::fabs(t.limit) : 1.0;
    double c = std::isnan(v) ? 100.0 : (t.upper() ? (v - t.limit) : (t.limit - v)) / scale;
    c = std::clamp(c, -10.0, 100.0);
    e.c[k + 1] = c;
    if (!t.met(v)) e.violation += std::max(c, 1e-12);
  }
  // The control effort (linear stage): within the chain's ranges plus the margin.
  double ce = -1.0;
  if (stage_ == Stage::linear && opt_.effort_limits && e.nominal.has_move) ce = e.effort.excess - opt_.effort_margin;
  e.c.back() = std::clamp(ce, -10.0, 100.0);
  if (ce > 0) e.violation += ce;
  const double obj = target_value(e, spec_.objective, spec_.response);
  e.objective = obj;  // +inf: never settles / reaches
  e.score = spec_.objective == Quantity::settling && !e.cosim ? e.score : obj;
  if (!std::isfinite(e.score)) e.score = 1e6;  // NLopt needs a finite value: the worst possible
}

Eval Problem::evaluate(const control::ControllerDesign& d, bool early_stop) {
  Eval e;
  e.c.assign(constraints(), 10.0);
  if (!d.problems().empty()) {
    e.c[0] = 100.0;
    return e;
  }
  control::Controller C;
  try {
    C = control::Controller(d);
  } catch (const std::invalid_argument&) {
    e.c[0] = 100.0;
    return e;
  }
  e.built = true;
  loop_part(C, e);
  if (!e.stable) return e;
  // Early stop only once a candidate meets every target: a run that misses one can then no
  // longer win, while before that the size of each miss ranks the compromises.
  if (stage_ == Stage::cosim) cosim_part(C, e, early_stop && have_feasible);
  constrain(e);
  return e;
}

double Problem::objective(const Eval& e) const { return e.stable ? e.score / obj_scale : 1e3; }

void Problem::track(const std::vector<double>& u, const Eval& e) {
  if (!e.stable) return;
  if (e.violation == 0.0) {
    if (!have_feasible || e.objective < best.objective || (e.objective == best.objective && e.score < best.score)) {
      have_feasible = true;
      best = e;
      best_u = u;
    }
  }
  if (!have_stable || e.violation < compromise.violation ||
      (e.violation == compromise.violation && e.objective < compromise.objective)) {
    have_stable = true;
    compromise = e;
    compromise_u = u;
  }
  // The best distinct candidates: feasible ones by score, then the others by violation.
  const double key = e.violation == 0.0 ? e.score / obj_scale : 1e6 + e.violation;
  auto close = [&](const Ranked& r) {
    for (std::size_t i = 0; i < u.size(); ++i)
      if (std::fabs(r.u[i] - u[i]) > 0.05) return false;
    return true;
  };
  for (auto& r : top)
    if (close(r)) {
      if (key < r.key) r = {u, key};
      std::stable_sort(top.begin(), top.end(), [](const Ranked& a, const Ranked& b) { return a.key < b.key; });
      return;
    }
  if (top.size() < keep || key < top.back().key) {
    if (top.size() >= keep) top.pop_back();
    top.push_back({u, key});
    std::stable_sort(top.begin(), top.end(), [](const Ranked& a, const Ranked& b) { return a.key < b.key; });
  }
}

void Problem::reset_tracking() {
  have_feasible = have_stable = false;
  last_u_.clear();
}

void run_stage(Problem& pb, int algorithm, unsigned n, int evals, std::vector<double>& x, double step,
               std::uint64_t seed) {
  if (evals <= 0) return;
  solvers::MinimizeOptions o;
  o.algorithm = static_cast<nlopt::algorithm>(algorithm);
  o.lower.assign(n, 0.0);
  o.upper.assign(n, 1.0);
  o.max_evaluations = evals;
  o.seed = seed;  // ISRES's own random numbers: the same seed gives the same candidates
  o.constraints = pb.constraints();
  if (o.algorithm == nlopt::LN_COBYLA) {
    o.initial_step = {step};
    o.xtol_rel = 1e-6;
  }
  // Roundoff-limited or forced stops keep the best tracked candidate (Problem tracks it).
  x = solvers::minimize([&pb](const double* u) { return pb.objective(pb.at(u)); }, x, o,
                        [&pb](const double* u, double* c) {
                          const Eval& e = pb.at(u);
                          for (std::size_t i = 0; i < pb.constraints(); ++i) c[i] = e.c[i];
                        })
          .x;
}

}  // namespace piezo::tune::detail
