#include "tune/tune.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include <fmt/format.h>

#include "analysis/loop_evaluator.hpp"
#include "batch/random.hpp"
#include "sim/simulator.hpp"
#include "solvers/nlopt_driver.hpp"
#include "tune/encoding.hpp"
#include "tune/initial_design.hpp"
#include "tune/problem.hpp"
#include "tune/rank.hpp"

namespace piezo::tune {

std::optional<control::ControllerDesign> design_of(const control::Controller& c, Family f) {
  return detail::own_design(c, f);
}

control::ControllerDesign initial_design(const Config& cfg, Family f, const Spec& spec) {
  const analysis::LoopEvaluator ev(cfg.scenario, cfg.analysis.loop, cfg.analysis.report);
  return detail::initial_from(cfg, ev, f, spec);
}

Config tuned_config(const Config& cfg, const control::ControllerDesign& d) {
  Config c = cfg;
  c.scenario.controller = control::Controller(d);
  return c;
}

namespace {
using namespace detail;
constexpr double kInf = std::numeric_limits<double>::infinity();

/// The plant samples, the robust check grid and the reference's last move of one tune.
struct Plan {
  Box box;
  std::vector<std::vector<double>> points;  ///< nominal first, then the box points
  std::vector<Sample> check;                ///< robust check grid (stability)
  bool has_move = false;
  bool cosim = false;  ///< co-simulate the reference's move (a move, and a chain to co-simulate)
  reference::Move move;
  metrics::MoveMetrics reference;  ///< the reference's own move
};

std::vector<Sample> loop_samples(const Config& cfg, const Plan& plan) {
  std::vector<Sample> out;
  for (const auto& v : plan.points) {
    Sample s;
    s.values = v;
    s.ev = evaluator_at(cfg, plan.box, v);  // its own buffers (no copy of a cached evaluator)
    out.push_back(std::move(s));
  }
  return out;
}

/// The linear stage of one family: ISRES then COBYLA from the best points, and the robust rounds.
void linear_stage(const Config& cfg, const Options& opt, Problem& pb, const Encoding& enc,
                  std::vector<Sample>& samples, Plan& plan, const std::vector<double>& u0,
                  const std::vector<double>& u_own) {
  const unsigned n = enc.dims();
  std::vector<double> x = u0;
  run_stage(pb, nlopt::GN_ISRES, n, opt.global_evaluations, x, 0.0, batch::derive_seed(opt.seed, pb.family_index));
  std::vector<std::vector<double>> starts;
  if (pb.have_feasible) starts.push_back(pb.best_u);
  if (pb.have_stable) starts.push_back(pb.compromise_u);
  starts.push_back(u0);
  if (!u_own.empty()) starts.push_back(u_own);
  for (std::size_t k = 0; k < starts.size(); ++k) {
    if (std::find(starts.begin(), starts.begin() + static_cast<long>(k), starts[k]) != starts.begin() + static_cast<long>(k))
      continue;
    x = starts[k];
    run_stage(pb, nlopt::LN_COBYLA, n, opt.local_evaluations, x, 0.05, 0);
  }
  if (pb.have_feasible) {  // a last, finer polish of the best
    x = pb.best_u;
    run_stage(pb, nlopt::LN_COBYLA, n, opt.local_evaluations, x, 0.01, 0);
  }
  // Robust mode: check the box on a grid; add unstable points and refine again.
  for (int round = 0; !plan.check.empty() && round < opt.robust_rounds; ++round) {
    const std::vector<double> u = pb.have_feasible ? pb.best_u : pb.have_stable ? pb.compromise_u : u0;
    control::ControllerDesign d = cfg.scenario.controller.design();
    enc.decode(u.data(), d);
    std::vector<std::pair<double, std::size_t>> bad;
    try {
      const control::Controller C(d);
      for (std::size_t i = 0; i < plan.check.size(); ++i) {
        const auto& s = plan.check[i].ev->evaluate(C);
        ++pb.evaluations;
        if (!s.stable || s.max_pole_radius > opt.max_pole_radius) bad.push_back({s.max_pole_radius, i});
      }
    } catch (const std::invalid_argument&) {
      break;
    }
    if (bad.empty()) break;
    std::sort(bad.begin(), bad.end(),
              [](const auto& a, const auto& b) { return a.first > b.first || (a.first == b.first && a.second < b.second); });
    for (std::size_t k = 0; k < std::min<std::size_t>(3, bad.size()); ++k) {
      Sample s;
      s.values = plan.check[bad[k].second].values;
      s.ev = evaluator_at(cfg, plan.box, s.values);
      samples.push_back(std::move(s));
    }
    pb.reset_tracking();
    std::vector<double> xr = u;
    pb.at(xr.data());
    run_stage(pb, nlopt::LN_COBYLA, n, opt.local_evaluations, xr, 0.05, 0);
  }
}

/// The family's outcome from the candidate's evaluation.
void fill_result(FamilyResult& fr, const Eval& e, const Eval& linear, const Spec& spec, Verdict verdict) {
  fr.nominal = e.nominal;
  fr.worst = e.worst;
  fr.objective = verdict == Verdict::cosim ? e.objective : linear.objective;
  fr.targets.clear();
  bool all = true, model_all = true;
  for (const auto& t : spec.targets) {
    TargetResult r;
    r.target = t;
    r.model = value_of(linear.worst, t.quantity, spec.response);
    r.value = verdict == Verdict::cosim ? target_value(e, t.quantity, spec.response) : r.model;
    r.met = t.met(r.value);
    all = all && r.met;
    model_all = model_all && t.met(r.model);
    fr.targets.push_back(r);
  }
  fr.model_feasible = linear.stable && model_all;
  fr.feasible = e.stable && all && (verdict == Verdict::model || e.cosim_complete);
}

/// The co-simulation of the family's final design: every sample in full (no early stop), and
/// the nominal plant once more with its trace kept, for the limits it runs into.
void cosim_numbers(const Config& cfg, const Plan& plan, FamilyResult& fr, const Eval& e) {
  CosimNumbers& cn = fr.cosim;
  cn.done = e.cosim;
  cn.status = e.cosim_status;
  cn.move = e.cosim_move;
  cn.worst = e.cosim_worst;
  cn.samples = plan.points.size();
  if (!plan.cosim) return;
  try {
    const Config tc = tuned_config(cfg, fr.design);
    sim::SimOptions so = tc.sim;
    if (so.integrator == sim::IntegratorKind::cvode || so.integrator == sim::IntegratorKind::exact)
      so.integrator = sim::IntegratorKind::auto_;
    const sim::SimResult r = sim::simulate(tc.scenario, so);
    cn.limits = limit_hits(tc.scenario, r, plan.move.t_start, r.t_end_reached);
  } catch (const std::exception&) {
    // the limits stay unnamed; the status above already says the run failed
  }
}

FamilyResult tune_family(const Config& cfg, const Spec& spec, const Options& opt, Family fam, std::size_t index,
                         Plan& plan) {
  FamilyResult fr;
  fr.family = fam;
  std::vector<Sample> samples = loop_samples(cfg, plan);
  const double Ts = cfg.scenario.controller.sample_time();
  Encoding enc;
  enc.fam = fam;
  enc.Ts = Ts;
  enc.f_r = plant_facts(*samples[0].ev, Ts).f_r;
  fr.initial = initial_from(cfg, *samples[0].ev, fam, spec);
  Problem pb(cfg, opt, spec, samples, plan.check, enc, Problem::Stage::linear);
  pb.family_index = index;
  pb.keep = static_cast<std::size_t>(opt.cosim_candidates);
  pb.budget = static_cast<std::size_t>(opt.global_evaluations + opt.local_evaluations + opt.cosim_evaluations);
  const Eval e0 = pb.evaluate(fr.initial);
  const double o0 = e0.stable ? e0.score : NAN;
  pb.obj_scale = std::isfinite(o0) && o0 > 0 && o0 < 1e6 ? o0 : 1e-3;
  const std::vector<double> u0 = enc.encode(fr.initial);
  pb.at(u0.data());
  std::vector<double> u_own;
  if (const auto own = own_design(cfg.scenario.controller, fam)) {
    u_own = enc.encode(*own);
    pb.at(u_own.data());
  }
  linear_stage(cfg, opt, pb, enc, samples, plan, u0, u_own);
  fr.evaluations = pb.evaluations;
  fr.stable = pb.have_feasible || pb.have_stable;
  if (!fr.stable) {
    fr.design = fr.initial;
    fr.objective = kInf;
    for (const auto& t : spec.targets) fr.targets.push_back({t, NAN, NAN, false});
    return fr;
  }
  std::vector<double> u = pb.have_feasible ? pb.best_u : pb.compromise_u;
  Eval linear = pb.have_feasible ? pb.best : pb.compromise;

  // The co-simulation stage: the linear stage's best distinct candidates on the co-simulated
  // move, then COBYLA from the best of them.
  std::vector<Sample> co = loop_samples(cfg, plan);
  if (plan.cosim)
    for (std::size_t i = 0; i < co.size(); ++i) co[i].cosim = make_runner(config_at(cfg, plan.box, co[i].values), spec, plan.move);
  Problem cp(cfg, opt, spec, co, plan.check, enc, Problem::Stage::cosim);
  cp.family_index = index;
  cp.budget = pb.budget;
  cp.candidates = pb.candidates;
  Eval final_eval = linear;
  if (plan.cosim) {
    std::vector<std::vector<double>> starts;
    starts.push_back(u);
    for (const auto& r : pb.top)
      if (std::find(starts.begin(), starts.end(), r.u) == starts.end()) starts.push_back(r.u);
    // The tuning principles' design and the scenario's own controller: slower, often the
    // better start where the chain clips what the linear loop asks for.
    for (const std::vector<double>* extra : {&u0, static_cast<const std::vector<double>*>(&u_own)})
      if (!extra->empty() && std::find(starts.begin(), starts.end(), *extra) == starts.end()) starts.push_back(*extra);
    {
      control::ControllerDesign d = cfg.scenario.controller.design();
      enc.decode(u.data(), d);
      const Eval first = cp.evaluate(d);
      const double s0 = first.stable ? first.score : NAN;
      cp.obj_scale = std::isfinite(s0) && s0 > 0 && s0 < 1e6 ? s0 : pb.obj_scale;
    }
    if (opt.verdict == Verdict::cosim) {
      for (const auto& s : starts) cp.at(s.data());
      if (cp.have_stable && opt.cosim_evaluations > 0) {
        std::vector<double> x = cp.have_feasible ? cp.best_u : cp.compromise_u;
        run_stage(cp, nlopt::LN_COBYLA, enc.dims(), opt.cosim_evaluations, x, 0.02, 0);
      }
      if (cp.have_feasible || cp.have_stable) u = cp.have_feasible ? cp.best_u : cp.compromise_u;
    }
    // The final numbers: every sample co-simulated in full (no early stop).
    control::ControllerDesign d = cfg.scenario.controller.design();
    enc.decode(u.data(), d);
    final_eval = cp.evaluate(d, false);
    linear = final_eval;  // the loop part of the same candidate
  }
  fr.design = cfg.scenario.controller.design();
  enc.decode(u.data(), fr.design);
  fr.evaluations = pb.evaluations + cp.evaluations;
  fr.cosim_runs = cp.cosim_runs;
  fill_result(fr, final_eval, linear, spec, plan.cosim ? opt.verdict : Verdict::model);
  if (plan.cosim) cosim_numbers(cfg, plan, fr, final_eval);
  fr.cosim.why = disagreement(cfg, spec, fr);
  return fr;
}

/// The stable interval of parameter j around its nominal value, the others nominal.
RobustReport stable_range(const Config& cfg, const Box& box, std::size_t j, const control::Controller& C,
                          double r_max, const RobustRange& asked) {
  RobustReport r;
  const config::Param& p = box.params[j];
  r.name = asked.name;
  r.path = p.path();
  r.unit = p.info().unit;
  r.nominal = box.nominal[j];
  r.asked_lo = box.lo[j];
  r.asked_hi = box.hi[j];
  auto stable_at_value = [&](double value) {
    std::vector<double> v = box.nominal;
    v[j] = value;
    if (!p.check(v[j]).empty()) return false;
    try {
      auto ev = evaluator_at(cfg, box, v);
      const auto& s = ev->evaluate(C);
      return s.stable && s.max_pole_radius <= r_max;
    } catch (const std::exception&) {
      return false;
    }
  };
  const double nom = box.nominal[j];
  r.lo_capped = r.hi_capped = true;
  if (nom == 0.0) {
    // A parameter that is 0 in the scenario (an output inductance, say): 40 steps across the
    // range asked, outwards from 0.
    double lo = 0.0, hi = 0.0;
    for (int k = 1; k <= 40 && r.asked_hi > 0; ++k) {
      const double v = r.asked_hi * k / 40.0;
      if (!stable_at_value(v)) {
        r.hi_capped = false;
        break;
      }
      hi = v;
    }
    for (int k = 1; k <= 40 && r.asked_lo < 0; ++k) {
      const double v = r.asked_lo * k / 40.0;
      if (!stable_at_value(v)) {
        r.lo_capped = false;
        break;
      }
      lo = v;
    }
    r.stable_lo = std::min(lo, r.asked_lo > 0 ? r.asked_lo : lo);
    r.stable_hi = hi;
    if (r.asked_lo > 0 && !stable_at_value(r.asked_lo)) r.stable_lo = r.stable_hi = 0.0;
    return r;
  }
  // 2.5 % steps from the nominal value outwards (5 % .. 400 %).
  double lo = 1.0, hi = 1.0;
  for (int k = 1; k <= 38; ++k) {
    const double f = 1.0 - 0.025 * k;
    if (!stable_at_value(f * nom)) {
      r.lo_capped = false;
      break;
    }
    lo = f;
  }
  for (int k = 1; k <= 120; ++k) {
    const double f = 1.0 + 0.025 * k;
    if (!stable_at_value(f * nom)) {
      r.hi_capped = false;
      break;
    }
    hi = f;
  }
  r.stable_lo = lo * nom;
  r.stable_hi = hi * nom;
  return r;
}


Plan make_plan(const Config& cfg, const Options& opt) {
  Plan plan;
  plan.box = make_box(cfg, opt.robust);
  plan.points.push_back(plan.box.nominal);
  for (auto& v : box_points(plan.box, opt.interior_samples, opt.seed))
    if (v != plan.box.nominal) plan.points.push_back(v);
  if (!plan.box.params.empty()) {
    const std::size_t nd = plan.box.params.size();
    int pts = opt.check_points;
    while (pts > 2 && std::pow(pts, static_cast<double>(nd)) > 2000.0) --pts;
    std::size_t total = 1;
    for (std::size_t j = 0; j < nd; ++j) total *= static_cast<std::size_t>(pts);
    for (std::size_t i = 0; i < total; ++i) {
      std::vector<double> v(nd);
      std::size_t r = i;
      for (std::size_t j = 0; j < nd; ++j, r /= static_cast<std::size_t>(pts))
        v[j] = plan.box.lo[j] +
               (plan.box.hi[j] - plan.box.lo[j]) * static_cast<double>(r % static_cast<std::size_t>(pts)) / (pts - 1);
      Sample s;
      s.values = v;
      s.ev = evaluator_at(cfg, plan.box, v);
      plan.check.push_back(std::move(s));
    }
  }
  analysis::LoopEvaluator probe(cfg.scenario, cfg.analysis.loop, cfg.analysis.report);
  plan.has_move = probe.evaluate(cfg.scenario.controller).has_move;
  plan.move = probe.reference_move();
  // A generic linear plant has no chain: sim::simulate refuses it, the stage is skipped.
  plan.cosim = plan.has_move && !cfg.scenario.linear_plant;
  if (plan.has_move) {
    const auto r = probe.move_reference();
    std::vector<double> t(r.size());
    const double Ts = cfg.scenario.controller.sample_time();
    const double n0 = std::ceil(plan.move.t_start / Ts - 1e-9);  // the first sample of the move
    for (std::size_t k = 0; k < r.size(); ++k) t[k] = (n0 + static_cast<double>(k)) * Ts;
    metrics::CurveView cv;
    cv.t = t.data();
    cv.y = r.data();
    cv.n = r.size();
    plan.reference = metrics::evaluate(cv, plan.move.t_start, t.back(), 0.0, 1.0, cfg.scenario.metrics);
  }
  return plan;
}

void check_inputs(const Config& cfg, const Spec& spec, const Options& opt) {
  spec.validate();
  opt.validate();
  const auto probs = cfg.problems();
  if (!probs.empty()) throw std::invalid_argument(probs.front());
  if (cfg.scenario.controller.structure() != control::Structure::feedback)
    throw std::invalid_argument("controller.type: tuning needs a feedback controller (the scenario is open loop)");
  if (cfg.analysis.loop.domain != lti::Domain::discrete)
    throw std::invalid_argument("analysis.domain: tuning works on the discretised loop (set it to discrete)");
}

void verify(const Config& cfg, const Spec& spec, Result& res) {
  const FamilyResult& w = res.families.front();
  Verification& vf = res.verification;
  vf.done = true;
  try {
    const Config tc = tuned_config(cfg, w.design);
    const sim::SimResult sr = sim::simulate(tc.scenario, tc.sim);
    vf.status = sr.status == sim::Status::ok ? "ok" : sr.status == sim::Status::refused ? "refused" : "diverged";
    if (sr.status != sim::Status::ok) vf.warnings.push_back("co-simulation " + vf.status + ": " + sr.message);
    for (const auto& wmsg : sr.warnings) vf.warnings.push_back("co-simulation: " + wmsg);
    for (const auto& why : w.cosim.why) vf.warnings.push_back("model vs co-simulation: " + why);
    if (sr.metrics.empty()) return;
    vf.cosim = sr.metrics.back();
    const auto& mv = sr.moves.back();
    const double span = mv.x_end - mv.x_start;
    const double t_end = std::min(sr.trace.t.empty() ? 0.0 : sr.trace.t.back(),
                                  mv.t_start + cfg.analysis.report.step_duration);
    for (std::size_t k = 0; k < sr.trace.size(); ++k) {
      const double t = sr.trace.t[k];
      if (t < mv.t_start || t > t_end) continue;
      res.curves.cosim_t.push_back(t - mv.t_start);
      res.curves.cosim_p.push_back(span != 0 ? (sr.trace.x_travel[k] - mv.x_start) / span : 0.0);
    }
    (void)spec;
  } catch (const std::exception& e) {
    vf.status = std::string("error: ") + e.what();
    vf.warnings.push_back("co-simulation failed: " + std::string(e.what()));
  }
}

void winner_curves(const Config& cfg, const Spec& spec, const Options& opt, Result& res, Plan& plan) {
  const FamilyResult& w = res.families.front();
  std::vector<Sample> base = loop_samples(cfg, plan);
  std::vector<Sample>& base_samples = base;
  const control::Controller C(w.design);
  {  // the winner's curves on the nominal loop
    analysis::LoopEvaluator& ev = *base_samples[0].ev;
    const analysis::LoopSummary& s = ev.evaluate(C);
    Curves& cv = res.curves;
    if (s.stable) {
      if (spec.response == Response::step) {
        const auto t = ev.step_t(), y = ev.step_y();
        const double fv = std::isfinite(s.final_value) && s.final_value != 0 ? s.final_value : 1.0;
        for (std::size_t k = 0; k < t.size(); ++k) {
          cv.model_t.push_back(t[k]);
          cv.model_p.push_back(y[k] / fv);
        }
      } else {
        const auto t = ev.move_t(), y = ev.move_y();
        const auto& mv = ev.reference_move();
        const double span = mv.x_end - mv.x_start;
        for (std::size_t k = 0; k < t.size(); ++k) {
          cv.model_t.push_back(t[k] - mv.t_start);
          cv.model_p.push_back(span != 0 ? (y[k] - mv.x_start) / span : 0.0);
        }
      }
    }
    const lti::RationalView L = ev.loop();
    const double f_lo = 10.0, f_hi = 0.99 * 0.5 / cfg.scenario.controller.sample_time();
    for (int k = 0; k < 400; ++k) {
      const double f = f_lo * std::pow(f_hi / f_lo, k / 399.0);
      const lti::Complex v = L.at(2 * M_PI * f);
      cv.f_hz.push_back(f);
      cv.l_db.push_back(20 * std::log10(std::abs(v)));
      cv.l_deg.push_back(std::arg(v) * 180.0 / M_PI);
    }
    for (std::size_t k = 1; k < cv.l_deg.size(); ++k)  // unwrap
      while (cv.l_deg[k] - cv.l_deg[k - 1] > 180.0) cv.l_deg[k] -= 360.0;
    for (std::size_t k = 1; k < cv.l_deg.size(); ++k)
      while (cv.l_deg[k] - cv.l_deg[k - 1] < -180.0) cv.l_deg[k] += 360.0;
    cv.gm_db = s.gm.value;
    cv.gm_hz = s.gm.freq_hz;
    cv.pm_deg = s.pm.value;
    cv.pm_hz = s.pm.freq_hz;
  }
  if (!plan.check.empty()) {
    res.box_points = plan.check.size();
    for (auto& c : plan.check) {
      const auto& s = c.ev->evaluate(C);
      if (!s.stable || s.max_pole_radius > opt.max_pole_radius) ++res.box_unstable;
    }
    for (std::size_t j = 0; j < plan.box.params.size(); ++j)
      res.robust.push_back(stable_range(cfg, plan.box, j, C, opt.max_pole_radius, opt.robust[j]));
  }

}

}  // namespace

Result tune(const Config& cfg, const Spec& given, const Options& asked) {
  Options opt = asked;
  const bool linear_plant = fit_to_plant(opt, cfg);
  Spec spec = given;
  if (opt.default_floors) add_default_floors(spec);
  check_inputs(cfg, spec, opt);
  if (spec.response == Response::reference) {
    analysis::LoopEvaluator probe(cfg.scenario, cfg.analysis.loop, cfg.analysis.report);
    if (!probe.evaluate(cfg.scenario.controller).has_move)
      throw std::invalid_argument("response reference: the scenario's reference has no move");
  }
  Result res;
  res.spec = spec;
  res.verdict = opt.verdict;
  res.linear_plant = linear_plant;
  if (linear_plant)
    res.verification.warnings.push_back(fmt::format(
        "co-simulation skipped: the {} plant has no chain to co-simulate; the verdict is the linear loop",
        cfg.scenario.linear_plant->type));
  Plan plan = make_plan(cfg, opt);
  res.reference = plan.reference;
  for (std::size_t i = 0; i < opt.families.size(); ++i) {
    res.families.push_back(tune_family(cfg, spec, opt, opt.families[i], i, plan));
    res.evaluations += res.families.back().evaluations;
    res.cosim_runs += res.families.back().cosim_runs;
  }
  rank_and_explain(res, spec, opt);
  const FamilyResult& w = res.families.front();
  res.winner = w.design;
  res.filter.used = to_string(w.family);
  if (opt.families == parse_families("auto")) {
    res.filter.given = "auto";
  } else {
    for (const Family f : opt.families) res.filter.given += (res.filter.given.empty() ? "" : ",") + to_string(f);
  }
  winner_curves(cfg, spec, opt, res, plan);
  res.statement = statement(res, opt, !plan.box.params.empty());
  if (opt.verify && w.stable) verify(cfg, spec, res);
  return res;
}

}  // namespace piezo::tune
