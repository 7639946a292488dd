// Exact zero-order-hold propagation of the affine chain: the test oracle for CVODE and a fast
// path for linear scenarios. Phi(h) and Gamma(h) come from one matrix exponential of the
// augmented matrix [[A, B], [0, 0]] h (Van Loan), cached per interval length.
#include <unsupported/Eigen/MatrixFunctions>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "sim/integrator.hpp"

namespace piezo::sim {
namespace {

class ExactZoh final : public Integrator {
 public:
  ExactZoh(const Plant& plant, const Scenario& sc) : force_(sc.disturbance.force) {
    plant.linear(A_, B_);
  }

  void reset(double t, const State& y, const Held& h, double, bool) override {
    t_ = t;
    y_ = y;
    held_ = h;
  }

  void advance(double t_out, State& y) override {
    const double h = t_out - t_;
    if (h > 0.0) {
      const auto& [phi, gam] = lookup(h);
      Eigen::Vector3d u(held_.v_target, force_ ? force_->at(t_) : 0.0, 1.0);
      y_ = phi * y_ + gam * u;
      t_ = t_out;
      ++stats_.steps;
    }
    y = y_;
  }

  IntegratorStats stats() const override { return stats_; }

 private:
  using Aug = Eigen::Matrix<double, kStates + 3, kStates + 3>;
  struct Entry {
    double h;
    StateMatrix phi;
    InputMatrix gam;
  };
  std::pair<const StateMatrix&, const InputMatrix&> lookup(double h) {
    for (const auto& e : cache_)
      if (std::fabs(e.h - h) <= 1e-12 * h) return {e.phi, e.gam};
    Aug M = Aug::Zero();
    M.topLeftCorner<kStates, kStates>() = A_ * h;
    M.topRightCorner<kStates, 3>() = B_ * h;
    const Aug E = M.exp();
    cache_.push_back({h, E.topLeftCorner<kStates, kStates>(), E.topRightCorner<kStates, 3>()});
    if (cache_.size() > 64) cache_.erase(cache_.begin());
    return {cache_.back().phi, cache_.back().gam};
  }

  std::optional<disturbance::Force> force_;
  StateMatrix A_;
  InputMatrix B_;
  std::vector<Entry> cache_;
  double t_ = 0.0;
  State y_ = State::Zero();
  Held held_;
  IntegratorStats stats_;
};

}  // namespace

std::unique_ptr<Integrator> make_exact(const Plant& plant, const Scenario& sc) {
  if (sc.disturbance.base && sc.chain.sensor.enabled && sc.chain.sensor.bandwidth_hz > 0)
    throw std::invalid_argument(
        "simulation.integrator: 'exact' needs a piecewise-constant input, but the base vibration drives the "
        "sensor filter; use 'cvode'");
  if (sc.disturbance.force && !sc.disturbance.force->piecewise_constant())
    throw std::invalid_argument("simulation.integrator: 'exact' needs a piecewise-constant force; use 'cvode'");
  return std::make_unique<ExactZoh>(plant, sc);
}

}  // namespace piezo::sim
