#pragma once
/// @file row_projector.hpp
/// Metrics-only rows on the exact path (sim::MetricsRun, internal to the simulator): travel,
/// current, V_amp and Vc at an offset h from a segment's anchor (y0, u0) as rows of the output
/// matrix times the propagators, P(h) = C_sel Phi(h) and Q(h) = C_sel Gamma(h) + D_sel, cached
/// per offset: a few dot products a row instead of a state propagation and four outputs. The
/// same numbers as the full run's rows to rounding (the state itself is propagated by the
/// integrator, from the same anchor).
///
/// The rows of a whole segment on the output grid (offsets j0 dt ... (j0 + m - 1) dt) are one
/// matrix per output (`Block`): a segment's travel, current or V_amp column is one
/// matrix-vector product with z = [y0; u0], written straight into the trace.

#include <array>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "plant/plant.hpp"
#include "sim/hold_cache.hpp"

namespace piezo::sim {

class RowProjector {
 public:
  static constexpr int kRows = 4;  // travel, current, v_amp, vc
  static constexpr int kZ = piezo::plant::kStates + piezo::plant::kInputs;  // z = [y0; u0]
  using Rows = Eigen::Matrix<double, kRows, piezo::plant::kStates, Eigen::RowMajor>;
  using Feed = Eigen::Matrix<double, kRows, piezo::plant::kInputs, Eigen::RowMajor>;
  using Out = Eigen::Matrix<double, kRows, 1>;
  using Z = std::array<double, kZ>;
  /// Output indices of a block (the first three rows of Rows).
  enum Output { travel = 0, current = 1, v_amp = 2 };
  struct Entry {
    double h;
    Rows p;
    Feed q;
  };
  /// The rows j0 .. j0 + m - 1 of a segment on the output grid: for each output o and each
  /// column c of z, the m coefficients of the rows (column-major), so that output o of row r is
  /// sum_c col(o, c)[r] z[c].
  class Block {
   public:
    long j0 = 0, m = 0;
    const double* col(int o, int c) const { return a_.data() + (static_cast<std::size_t>(o) * kZ + c) * m; }
    /// out[r - r0] = output o of rows r0 <= r < r1 at z (zero entries of z skipped: exact).
    void eval(int o, const Z& z, long r0, long r1, double* out) const;

   private:
    friend class RowProjector;
    std::vector<double> a_;  // [output][column of z][row]
    std::array<bool, 3 * kZ> used_{};  // [output][column of z]: not all zero
  };

  /// `cache` holds the plant's propagators (it outlives the projector).
  RowProjector(const piezo::plant::Description& d, HoldCache& cache, double dt);

  /// True when built for this description's outputs.
  bool serves(const piezo::plant::Description& d, double dt) const;

  /// The current alone at offset h (a row that is only checked against the current limits).
  double current_at(double h, const piezo::plant::StateVector& y0, const piezo::plant::InputVector& u0) {
    if (h <= 0.0) return c_.row(1).dot(y0) + d_.row(1).dot(u0);
    const Entry& e = get(h);
    return e.p.row(1).dot(y0) + e.q.row(1).dot(u0);
  }

  /// The four outputs at offset h >= 0 from the anchor (y0, u0).
  Out at(double h, const piezo::plant::StateVector& y0, const piezo::plant::InputVector& u0) {
    if (h <= 0.0) return c_ * y0 + d_ * u0;
    const Entry& e = get(h);
    return e.p * y0 + e.q * u0;
  }

  /// The block of the m rows k0 .. k0 + m - 1 of a segment anchored at t_seg, whose first row
  /// lies j0 output steps after the anchor; row r's offset is (k0 + r) dt - t_seg, as the
  /// row-by-row path computes it. Built on the first request of (j0, m), kept for later segments.
  const Block& block(long j0, long m, long k0, double t_seg);
  /// Most rows of one block (longer segments go row by row).
  static constexpr long kMaxBlockRows = 4096;

 private:
  const Entry& get(double h);
  const Entry& find_or_add(double h);

  static constexpr std::size_t kIndexed = 64;
  static constexpr std::size_t kBlocks = 8;
  HoldCache& cache_;
  double dt_ = 0.0;  ///< the output grid step the index counts in
  Rows c_;
  Feed d_;
  std::vector<Entry> entries_;
  std::array<long, kIndexed> by_step_{};
  std::size_t last_ = 0;
  std::vector<Block> blocks_;
  std::size_t last_block_ = 0;
};

}  // namespace piezo::sim
