// Multi-stack stress-wave model (ch. 7.4) integrated by CVODE 6.4 with a sparse (KLU), banded or
// dense direct linear solver. Model, per element s (length h = L/E, stiffness k_s = E A / h, mass m_s = rho A h)
// of stack i with voltage V_i: tension F_s = k_s (x_s - x_{s-1}) + c_s (v_s - v_{s-1}) - T V_i
// (the piezo effect as a free extension T V_i / k_s of every element of the stack, eq. 5.2's T);
// node j: m_j v_j' = F_{j+1} - F_j (F = 0 above the top; base fixed). The lumped chain is the
// finite-difference form of eq. 7.3-7.5. Stack i's electrical side follows eq. 5.1:
// C V_i' = I_i - T (v_top,i - v_bottom,i), I_i = (V_supply - V_i) / R after its switch closes, else 0
// (idle: open) or -V_i / R (idle: shorted).
#include "stacks/stack_simulation.hpp"

#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_band.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <stdexcept>

#include <fmt/format.h>

#include "solvers/cvode.hpp"
#include "units/quantity.hpp"

namespace piezo::stacks {

namespace {

/// The lumped chain: layout, element constants and the switch states.
struct Model {
  int N = 0, E = 0, n = 0, M = 0;  // stacks, elements per stack, states, nodes
  double ks = 0, cs = 0, T = 0, C = 0, R = 0, vs = 0;
  std::vector<double> inv_m;   // per node 1..M (index j-1)
  std::vector<char> closed;    // per stack
  bool idle_shorted = false;

  // Stack i's block of 1 + 2E states holds its voltage between its lower and upper half of
  // nodes: V_i couples only to the top nodes of stack i and i - 1 (the piezo force T V_i of the
  // interior elements cancels node by node), so the half-bandwidth is about E instead of 2E.
  int iv(int i) const { return i * (1 + 2 * E) + 2 * (E / 2); }
  int ix(int j) const {  // node j >= 1: position, velocity at ix(j) + 1
    const int i = (j - 1) / E, k = (j - 1) % E;
    return i * (1 + 2 * E) + 2 * k + (k >= E / 2 ? 1 : 0);
  }
  int stack_of_segment(int s) const { return (s - 1) / E; }

  explicit Model(const StackActuator& a) {
    N = a.count, E = a.elements, n = a.states(), M = N * E;
    const double h = a.length / E;
    ks = a.youngs * a.area / h;
    cs = ks / (a.quality_factor * a.first_mode());  // zeta_1 = 1 / (2 Q) from c = 2 zeta_1 k / omega_1
    T = a.force_factor();
    C = a.capacitance_used(), R = a.r_switch, vs = a.v_supply;
    const double ms = a.density * a.area * h;
    inv_m.assign(static_cast<std::size_t>(M), 1.0 / ms);
    inv_m.back() = 1.0 / (0.5 * ms + a.load);
    closed.assign(static_cast<std::size_t>(N), 0);
    idle_shorted = a.idle_shorted;
  }
  /// Current into stack i at voltage v: from the supply once closed, to 0 V when idle and shorted.
  double current(int i, double v) const {
    if (closed[static_cast<std::size_t>(i)]) return (vs - v) / R;
    return idle_shorted ? -v / R : 0.0;
  }
  bool conducting(int i) const { return closed[static_cast<std::size_t>(i)] || idle_shorted; }

  void rhs(const double* y, double* dy) const {
    auto x = [&](int j) { return j == 0 ? 0.0 : y[ix(j)]; };
    auto v = [&](int j) { return j == 0 ? 0.0 : y[ix(j) + 1]; };
    auto force = [&](int s) {  // tension in segment s (between nodes s-1 and s)
      if (s > M) return 0.0;
      return ks * (x(s) - x(s - 1)) + cs * (v(s) - v(s - 1)) - T * y[iv(stack_of_segment(s))];
    };
    double f_below = force(1);
    for (int j = 1; j <= M; ++j) {
      const double f_above = force(j + 1);
      dy[ix(j)] = v(j);
      dy[ix(j) + 1] = (f_above - f_below) * inv_m[static_cast<std::size_t>(j - 1)];
      f_below = f_above;
    }
    for (int i = 0; i < N; ++i) {
      const double vi = y[iv(i)];
      dy[iv(i)] = (current(i, vi) - T * (v((i + 1) * E) - v(i * E))) / C;
    }
  }

  /// Calls put(row, col, value) for every Jacobian entry (entries of one position are summed).
  template <class Put>
  void jacobian(Put&& put) const {
    for (int j = 1; j <= M; ++j) {
      const int r = ix(j);
      const double im = inv_m[static_cast<std::size_t>(j - 1)];
      put(r, r + 1, 1.0);
      put(r, r, 0.0);  // a structural diagonal: the sparse Newton matrix I - gamma J needs no insertion
      // -F_j: segment j between j-1 and j
      put(r + 1, r, -ks * im), put(r + 1, r + 1, -cs * im);
      if (j > 1) put(r + 1, ix(j - 1), ks * im), put(r + 1, ix(j - 1) + 1, cs * im);
      // T V of segments j and j + 1: cancels unless node j is a stack's top.
      const bool top_of_stack = j % E == 0;
      if (top_of_stack) put(r + 1, iv(stack_of_segment(j)), T * im);
      if (j < M) {  // +F_{j+1}
        put(r + 1, ix(j + 1), ks * im), put(r + 1, ix(j + 1) + 1, cs * im);
        put(r + 1, r, -ks * im), put(r + 1, r + 1, -cs * im);
        if (top_of_stack) put(r + 1, iv(stack_of_segment(j + 1)), -T * im);
      }
    }
    for (int i = 0; i < N; ++i) {
      const int r = iv(i);
      put(r, r, conducting(i) ? -1.0 / (R * C) : 0.0);  // always in the pattern (the sparse structure is fixed)
      put(r, ix((i + 1) * E) + 1, -T / C);
      if (i > 0) put(r, ix(i * E) + 1, T / C);
    }
  }

  void bandwidth(int& mu, int& ml) const {
    mu = ml = 0;
    jacobian([&](int r, int c, double) { mu = std::max(mu, c - r), ml = std::max(ml, r - c); });
  }
};

int rhs_fn(sunrealtype, N_Vector y, N_Vector dy, void* data);

int jac_band(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* data, N_Vector, N_Vector, N_Vector);
int jac_dense(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* data, N_Vector, N_Vector, N_Vector);
int jac_band_impl(SUNMatrix J, const Model* m) {
  SUNMatZero(J);
  m->jacobian([&](int r, int c, double v) { SM_ELEMENT_B(J, r, c) += v; });
  return 0;
}

int jac_dense_impl(SUNMatrix J, const Model* m) {
  SUNMatZero(J);
  m->jacobian([&](int r, int c, double v) { SM_ELEMENT_D(J, r, c) += v; });
  return 0;
}

/// Compressed-sparse-column pattern of the Jacobian, built once; jac_sparse fills its values.
struct SparsePattern {
  std::vector<sunindextype> col_ptr, row;
  std::vector<std::vector<std::pair<int, sunindextype>>> slot;  // per column: (row, index into data)
  void build(const Model& m) {
    std::vector<std::vector<int>> rows(static_cast<std::size_t>(m.n));
    m.jacobian([&](int r, int c, double) { rows[static_cast<std::size_t>(c)].push_back(r); });
    col_ptr.assign(1, 0);
    row.clear();
    slot.assign(static_cast<std::size_t>(m.n), {});
    for (int c = 0; c < m.n; ++c) {
      auto& rc = rows[static_cast<std::size_t>(c)];
      std::sort(rc.begin(), rc.end());
      rc.erase(std::unique(rc.begin(), rc.end()), rc.end());
      for (int r : rc) slot[static_cast<std::size_t>(c)].push_back({r, static_cast<sunindextype>(row.size())}), row.push_back(r);
      col_ptr.push_back(static_cast<sunindextype>(row.size()));
    }
  }
  sunindextype index(int r, int c) const {
    for (const auto& [rr, k] : slot[static_cast<std::size_t>(c)])
      if (rr == r) return k;
    return -1;
  }
};

/// CVODE's user data for every solver: the model, and the pattern for the sparse one.
struct UserData {
  const Model* model;
  const SparsePattern* pattern;
};

int jac_sparse(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* data, N_Vector, N_Vector, N_Vector) {
  const auto* d = static_cast<const UserData*>(data);
  const auto& p = *d->pattern;
  std::copy(p.col_ptr.begin(), p.col_ptr.end(), SUNSparseMatrix_IndexPointers(J));
  std::copy(p.row.begin(), p.row.end(), SUNSparseMatrix_IndexValues(J));
  double* v = SUNSparseMatrix_Data(J);
  std::fill(v, v + p.row.size(), 0.0);
  d->model->jacobian([&](int r, int c, double x) { v[p.index(r, c)] += x; });
  return 0;
}

int rhs_fn(sunrealtype, N_Vector y, N_Vector dy, void* data) {
  static_cast<const UserData*>(data)->model->rhs(N_VGetArrayPointer(y), N_VGetArrayPointer(dy));
  return 0;
}
int jac_band(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* data, N_Vector, N_Vector, N_Vector) {
  return jac_band_impl(J, static_cast<const UserData*>(data)->model);
}
int jac_dense(sunrealtype, N_Vector, N_Vector, SUNMatrix J, void* data, N_Vector, N_Vector, N_Vector) {
  return jac_dense_impl(J, static_cast<const UserData*>(data)->model);
}

/// The CVODE set-up of one run: tolerances scaled per state, the solver's matrix layout.
solvers::CvodeSetup cvode_setup(const Model& m, const StackActuator& a, const StackSimOptions& opt, void* data) {
  solvers::CvodeSetup s;
  s.n = m.n;
  s.rhs = rhs_fn;
  s.user_data = data;
  s.rtol = opt.rtol;
  s.max_steps = opt.max_steps;
  s.atol.assign(static_cast<std::size_t>(m.n), 0.0);
  const double x_scale = std::max(std::fabs(a.full_stroke()), 1e-9), v_scale = x_scale * a.first_mode();
  auto tol = [&](int i) -> double& { return s.atol[static_cast<std::size_t>(i)]; };
  for (int i = 0; i < m.N; ++i) tol(m.iv(i)) = opt.atol * std::max(std::fabs(a.v_supply), 1.0);
  for (int j = 1; j <= m.M; ++j) tol(m.ix(j)) = opt.atol * x_scale, tol(m.ix(j) + 1) = opt.atol * v_scale;
  m.bandwidth(s.mu, s.ml);
  s.linear = opt.solver == LinearSolver::band     ? solvers::CvodeLinear::band
             : opt.solver == LinearSolver::sparse ? solvers::CvodeLinear::sparse
                                                  : solvers::CvodeLinear::dense;
  s.jac = opt.solver == LinearSolver::sparse ? jac_sparse : opt.solver == LinearSolver::band ? jac_band : jac_dense;
  return s;
}

/// One run's CVODE (solvers::CvodeSolver owns the SUNDIALS objects) and its counters across restarts.
class Solver {
 public:
  Solver(Model& m, const StackActuator& a, const StackSimOptions& opt) {
    data_ = {&m, &pattern_};
    solvers::CvodeSetup setup = cvode_setup(m, a, opt, &data_);
    mu_ = setup.mu, ml_ = setup.ml;
    if (opt.solver == LinearSolver::sparse) {
      pattern_.build(m);
      nnz_ = static_cast<long>(pattern_.row.size());
      setup.nonzeros = nnz_;
    }
    cv_ = std::make_unique<solvers::CvodeSolver>(setup);
    mem_ = cv_->mem();
    y_ = cv_->y();
  }
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;

  static void check(int flag, const char* what) { solvers::cvode_check(flag, what); }
  void restart(double t) {
    add_counters(done_);  // CVodeReInit zeroes CVODE's counters: keep what this segment did
    check(CVodeReInit(mem_, t, y_), "CVodeReInit");
    stop_ = -1.0;  // set the stop time again after a restart
    ++restarts_;
  }
  /// Integrates to t_out, never past t_stop; returns the CVODE flag.
  int advance(double t_out, double t_stop, double& t) {
    if (t_stop != stop_) check(CVodeSetStopTime(mem_, t_stop), "CVodeSetStopTime"), stop_ = t_stop;
    return CVode(mem_, t_out, y_, &t, CV_NORMAL);
  }
  const double* y() const { return N_VGetArrayPointer(y_); }
  void add_counters(StackStats& s) const {
    const solvers::CvodeCounters c = cv_->counters();
    s.steps += c.steps, s.rhs_evals += c.rhs_evals, s.jac_evals += c.jac_evals;
    s.lin_setups += c.lin_setups, s.error_test_fails += c.error_test_fails;
  }
  /// Counters summed over every segment between restarts.
  void stats(StackStats& s) const {
    s.steps = done_.steps, s.rhs_evals = done_.rhs_evals, s.jac_evals = done_.jac_evals;
    s.lin_setups = done_.lin_setups, s.error_test_fails = done_.error_test_fails;
    add_counters(s);
    s.restarts = restarts_;
    s.mu = mu_, s.ml = ml_;
    s.nonzeros = nnz_;
  }

 private:
  std::unique_ptr<solvers::CvodeSolver> cv_;
  N_Vector y_ = nullptr;
  void* mem_ = nullptr;
  int mu_ = 0, ml_ = 0;
  long restarts_ = 0, nnz_ = 0;
  StackStats done_;  ///< counters of the finished segments
  SparsePattern pattern_;
  UserData data_{};
  double stop_ = -1.0;
};

}  // namespace

double work_estimate(const StackActuator& a, const StackSimOptions& opt) {
  const double rows = opt.output_dt > 0.0 ? opt.t_end / opt.output_dt + 1 : 0.0;
  return static_cast<double>(a.states()) * std::max(rows, 3000.0);
}

void validate(const StackActuator& a, const StackSimOptions& opt) {
  if (!(opt.t_end > 0.0) || !std::isfinite(opt.t_end)) throw std::invalid_argument("simulation.t_end: expected > 0 s");
  if (!(opt.output_dt > 0.0) || !(opt.output_dt <= opt.t_end))
    throw std::invalid_argument(fmt::format("simulation.output_dt: expected within (0, t_end = {}]", units::format(opt.t_end, "s")));
  if (opt.t_end / opt.output_dt > 2e7)
    throw std::invalid_argument(fmt::format("simulation.output_dt: {} rows of output; at most 2e7", opt.t_end / opt.output_dt));
  if (const auto p = a.problems(opt.t_end); !p.empty()) throw std::invalid_argument(p.front());
  const double bytes = (opt.t_end / opt.output_dt + 2) * (3.0 * a.count + 5) * 8.0;
  if (bytes > kMaxTraceBytes)
    throw std::invalid_argument(fmt::format("simulation.output_dt: the trace would take {:.0f} MiB ({} stacks, {:.3g} rows); at most {:.0f} MiB",
                                            bytes / 1048576, a.count, opt.t_end / opt.output_dt, kMaxTraceBytes / 1048576));
  if (const double w = work_estimate(a, opt); w > kMaxWork)
    throw std::invalid_argument(fmt::format(
        "stacks: {} stacks x {} elements ({} states) over {:.3g} output rows is about {:.2g} state-steps of work "
        "(about {:.0f} min; limit {:.2g}): raise simulation.output_dt, shorten simulation.t_end or use fewer elements",
        a.count, a.elements, a.states(), opt.t_end / opt.output_dt, w, w * 0.24e-6 / 60, kMaxWork));
  if (opt.solver == LinearSolver::dense && a.states() > kMaxDenseStates)
    throw std::invalid_argument(fmt::format("stacks.linear_solver: dense needs {} x {} doubles; at most {} states (use sparse or band)",
                                            a.states(), a.states(), kMaxDenseStates));
}

namespace {

StackResult run(const StackActuator& a, const StackSimOptions& opt, bool keep_trace) {
  validate(a, opt);
  Model m(a);
  StackResult r;
  r.triggers = a.trigger_times();
  r.full_stroke = a.full_stroke();
  r.transit_time = a.transit_time();
  r.first_mode_hz = a.first_mode() / (2 * M_PI);
  r.stats.states = m.n;
  r.stats.solver = opt.solver;
  Solver s(m, a, opt);

  // Events: the switch closings, in time order (equal times close together).
  std::vector<double> events = r.triggers;
  std::sort(events.begin(), events.end());
  events.erase(std::unique(events.begin(), events.end()), events.end());

  // The uniform grid, plus a last row at t_end when the grid does not land on it (so every
  // closing before t_end takes effect within the run).
  const long grid_rows = static_cast<long>(std::floor(opt.t_end / opt.output_dt + 1e-9)) + 1;
  const bool extra_row = (grid_rows - 1) * opt.output_dt < opt.t_end * (1 - 1e-12);
  const long rows = grid_rows + (extra_row ? 1 : 0);
  auto row_time = [&](long k) { return extra_row && k == rows - 1 ? opt.t_end : k * opt.output_dt; };
  StackTrace& tr = r.trace;
  std::vector<double> x_top, i_total, v_sup, i2_sum;
  const auto N = static_cast<std::size_t>(m.N);
  if (keep_trace) {
    tr.v.assign(N, {}), tr.i.assign(N, {}), tr.d.assign(N, {});
    for (std::size_t k = 0; k < N; ++k) tr.v[k].reserve(rows), tr.i[k].reserve(rows), tr.d[k].reserve(rows);
  }
  tr.t.reserve(static_cast<std::size_t>(rows));
  x_top.reserve(static_cast<std::size_t>(rows)), i_total.reserve(static_cast<std::size_t>(rows));
  auto record = [&](double t) {
    const double* y = s.y();
    double itot = 0.0, i2 = 0.0;
    tr.t.push_back(t);
    for (int i = 0; i < m.N; ++i) {
      const double cur = m.current(i, y[m.iv(i)]);
      itot += cur, i2 += cur * cur;
      if (keep_trace) {
        const auto k = static_cast<std::size_t>(i);
        tr.v[k].push_back(y[m.iv(i)]), tr.i[k].push_back(cur), tr.d[k].push_back(y[m.ix((i + 1) * m.E)]);
      }
    }
    x_top.push_back(y[m.ix(m.M)]);
    i_total.push_back(itot);
    v_sup.push_back(m.vs);
    i2_sum.push_back(i2);
  };

  std::size_t next_event = 0;
  double t = 0.0;
  auto close_due = [&](double now) {  // every switch due closes, then one restart
    bool any = false;
    while (next_event < events.size() && events[next_event] <= now + 1e-9 * opt.output_dt) {
      for (int i = 0; i < m.N; ++i)
        if (r.triggers[static_cast<std::size_t>(i)] == events[next_event]) m.closed[static_cast<std::size_t>(i)] = 1;
      ++next_event;
      any = true;
    }
    if (any) s.restart(now);
  };
  close_due(0.0);
  record(0.0);
  bool ok = true;
  for (long k = 1; k < rows && ok; ++k) {
    const double t_out = row_time(k);
    while (ok) {
      // An event within a hair of the output time is taken at the output time (no 1e-21 s step).
      const bool event_first = next_event < events.size() && events[next_event] < t_out - 1e-9 * opt.output_dt;
      const double t_stop = event_first ? events[next_event] : t_out;
      // CVODE steps freely and interpolates the output; it never steps past the next closing.
      const double horizon = next_event < events.size() ? events[next_event] : opt.t_end;
      const int flag = s.advance(t_stop, std::max(horizon, t_stop), t);
      if (flag < 0) {
        ok = false;
        r.message = fmt::format("CVODE stopped at t = {}: {}", units::format(t, "s"), solvers::cvode_flag_name(flag));
        break;
      }
      if (t_stop < t_out) {
        close_due(t_stop);
        continue;
      }
      close_due(t_out);  // a closing on the output time takes effect from this row on
      break;
    }
    if (ok) record(t_out);
  }
  r.termination = ok ? solvers::Termination::converged : solvers::Termination::failure;
  r.t_end_reached = tr.t.back();
  s.stats(r.stats);

  metrics::CurveView c;
  c.t = tr.t.data(), c.y = x_top.data(), c.n = tr.t.size();
  c.current = i_total.data(), c.voltage = v_sup.data();
  const double t0 = *std::min_element(r.triggers.begin(), r.triggers.end());
  r.top = metrics::evaluate(c, t0, r.t_end_reached, 0.0, r.full_stroke, opt.metrics);
  // The switch loss is per stack (sum of I_k^2 R), not (sum of I_k)^2 R: trapezoid over the window.
  double loss = 0.0;
  for (std::size_t k = 1; k < tr.t.size(); ++k)
    if (tr.t[k] > t0) loss += 0.5 * (i2_sum[k] + i2_sum[k - 1]) * (tr.t[k] - tr.t[k - 1]) * a.r_switch;
  r.top.r_loss = loss;
  if (!keep_trace) tr.t.clear(), tr.t.shrink_to_fit();
  return r;
}

}  // namespace

StackResult simulate(const StackActuator& a, const StackSimOptions& opt) { return run(a, opt, true); }
StackResult simulate_metrics(const StackActuator& a, const StackSimOptions& opt) { return run(a, opt, false); }

}  // namespace piezo::stacks
