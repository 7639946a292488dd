#include "sim/row_projector.hpp"

#include <algorithm>
#include <cmath>

namespace piezo::sim {

namespace pl = piezo::plant;

namespace {
constexpr int kProjectedOutputs[RowProjector::kRows] = {pl::kOutTravel, pl::kOutCurrent, pl::kOutVamp, pl::kOutVc};
}  // namespace

void RowProjector::Block::eval(int o, const Z& z, long r0, long r1, double* out) const {
  // Only the columns where z is not zero (adding their exact zeros changes nothing); each row's
  // sum in the order of the columns, four rows at a time in registers.
  std::array<const double*, kZ> a;
  std::array<double, kZ> w;
  int nz = 0;
  for (int c = 0; c < kZ; ++c) {
    const double zc = z[static_cast<std::size_t>(c)];
    // A zero weight, or a column of zeros times a finite weight, adds exact zeros.
    if (zc == 0.0 || (!used_[static_cast<std::size_t>(o * kZ + c)] && std::isfinite(zc))) continue;
    a[static_cast<std::size_t>(nz)] = col(o, c);
    w[static_cast<std::size_t>(nz++)] = zc;
  }
  long r = r0;
  for (; r + 4 <= r1; r += 4) {
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    for (int k = 0; k < nz; ++k) {
      const double* p = a[static_cast<std::size_t>(k)] + r;
      const double wk = w[static_cast<std::size_t>(k)];
      s0 += p[0] * wk;
      s1 += p[1] * wk;
      s2 += p[2] * wk;
      s3 += p[3] * wk;
    }
    out[r - r0] = s0;
    out[r - r0 + 1] = s1;
    out[r - r0 + 2] = s2;
    out[r - r0 + 3] = s3;
  }
  for (; r < r1; ++r) {
    double s = 0.0;
    for (int k = 0; k < nz; ++k) s += a[static_cast<std::size_t>(k)][r] * w[static_cast<std::size_t>(k)];
    out[r - r0] = s;
  }
}

RowProjector::RowProjector(const pl::Description& d, HoldCache& cache, double dt) : cache_(cache), dt_(dt) {
  by_step_.fill(-1);
  entries_.reserve(HoldCache::kSize);
  for (int r = 0; r < kRows; ++r) {
    c_.row(r) = d.C.row(kProjectedOutputs[r]);
    d_.row(r) = d.D.row(kProjectedOutputs[r]);
  }
}

bool RowProjector::serves(const pl::Description& d, double dt) const {
  if (dt != dt_) return false;
  for (int r = 0; r < kRows; ++r)
    if (c_.row(r) != d.C.row(kProjectedOutputs[r]) || d_.row(r) != d.D.row(kProjectedOutputs[r])) return false;
  return true;
}

const RowProjector::Block& RowProjector::block(long j0, long m, long k0, double t_seg) {
  if (last_block_ < blocks_.size() && blocks_[last_block_].j0 == j0 && blocks_[last_block_].m == m)
    return blocks_[last_block_];
  for (std::size_t i = 0; i < blocks_.size(); ++i)
    if (blocks_[i].j0 == j0 && blocks_[i].m == m) return blocks_[last_block_ = i];
  Block b;
  b.j0 = j0;
  b.m = m;
  b.a_.assign(static_cast<std::size_t>(3 * kZ * m), 0.0);
  for (long r = 0; r < m; ++r) {
    const double h = static_cast<double>(k0 + r) * dt_ - t_seg;
    Rows p = c_;
    Feed q = d_;
    if (h > 0.0) {
      const Entry& e = get(h);
      p = e.p;
      q = e.q;
    }
    for (int o = 0; o < 3; ++o) {
      for (int c = 0; c < pl::kStates; ++c) b.a_[static_cast<std::size_t>((o * kZ + c) * m + r)] = p(o, c);
      for (int c = 0; c < pl::kInputs; ++c)
        b.a_[static_cast<std::size_t>((o * kZ + pl::kStates + c) * m + r)] = q(o, c);
    }
  }
  for (int o = 0; o < 3; ++o)
    for (int c = 0; c < kZ; ++c) {
      const double* a = b.col(o, c);
      b.used_[static_cast<std::size_t>(o * kZ + c)] = std::any_of(a, a + m, [](double v) { return v != 0.0; });
    }
  if (blocks_.size() >= kBlocks) blocks_.erase(blocks_.begin());
  blocks_.push_back(std::move(b));
  last_block_ = blocks_.size() - 1;
  return blocks_.back();
}

const RowProjector::Entry& RowProjector::get(double h) {
  // Offsets that are whole output steps (the usual case: rows on the sample grid) are looked
  // up by their index; others by value.
  const double q = dt_ > 0 ? h / dt_ : -1.0;
  if (q >= 0.0 && q < static_cast<double>(kIndexed)) {
    const auto i = static_cast<std::size_t>(q + 0.5);
    if (std::fabs(q - static_cast<double>(i)) <= 1e-9 * std::max(1.0, q)) {
      if (by_step_[i] < 0) by_step_[i] = static_cast<long>(&find_or_add(h) - entries_.data());
      const Entry& e = entries_[static_cast<std::size_t>(by_step_[i])];
      if (HoldCache::same_step(e.h, h)) return e;
    }
  }
  return find_or_add(h);
}

const RowProjector::Entry& RowProjector::find_or_add(double h) {
  auto same = [h](const Entry& e) { return HoldCache::same_step(e.h, h); };
  if (last_ + 1 < entries_.size() && same(entries_[last_ + 1])) return entries_[++last_];
  if (last_ < entries_.size() && same(entries_[last_])) return entries_[last_];
  for (std::size_t i = 0; i < entries_.size(); ++i)
    if (same(entries_[i])) return entries_[last_ = i];
  const HoldCache::Entry& z = cache_.get(h);
  if (entries_.size() >= HoldCache::kSize) {  // evicting moves the entries: forget the index
    entries_.erase(entries_.begin());
    by_step_.fill(-1);
  }
  entries_.push_back({h, c_ * z.phi, c_ * z.gam + d_});
  last_ = entries_.size() - 1;
  return entries_.back();
}

}  // namespace piezo::sim
