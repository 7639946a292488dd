// Exact propagation of the linear description with held or ramped inputs: the test oracle for
// CVODE and the fast path for linear scenarios and drives. Over a step h with
// u(s) = u0 + du s/h:  y(h) = Phi y + Gamma u0 + Ramp du, the three blocks from the one Van Loan
// exponential of lti::hold_integrals, cached per step length (sim/hold_cache.hpp).
#include <stdexcept>

#include "sim/hold_cache.hpp"
#include "sim/integrator.hpp"

namespace piezo::sim {
namespace {

class ExactZoh final : public Integrator {
 public:
  ExactZoh(const Plant& plant, const Scenario& sc)
      : plant_(plant),
        force_ramps_(sc.disturbance.force && !sc.disturbance.force->piecewise_constant()),
        cache_(plant.description().A, plant.description().B, true) {}

  void reset(double t, const State& y, const Held& h, double, Jump) override {
    t_ = t;
    y_ = y;
    held_ = h;
    held_.drive = nullptr;  // a drive is propagated segment by segment (Held::v, v_slope)
  }

  void advance(double t_out, State& y) override {
    const double h = t_out - t_;
    if (h > 0.0) {
      const HoldCache::Entry& e = cache_.get(h);
      const InputVector u0 = plant_.input(t_, held_);
      y_ = e.phi * y_ + e.gam * u0;
      if (held_.v_slope != 0.0 || force_ramps_) {  // first-order hold: the ramp part of the input
        InputVector du = InputVector::Zero();
        du[piezo::plant::kInV] = held_.v_slope * h;
        if (force_ramps_) du[piezo::plant::kInForce] = plant_.force(t_out) - u0[piezo::plant::kInForce];
        y_ += e.ramp * du;
      }
      t_ = t_out;
      ++stats_.steps;
    }
    y = y_;
  }

  IntegratorStats stats() const override { return stats_; }

 private:
  const Plant& plant_;
  bool force_ramps_;
  HoldCache cache_;
  double t_ = 0.0;
  State y_ = State::Zero();
  Held held_;
  IntegratorStats stats_;
};

}  // namespace

std::unique_ptr<Integrator> make_exact(const Plant& plant, const Scenario& sc) {
  if (sc.disturbance.base && sc.chain.sensor.enabled && sc.chain.sensor.bandwidth_hz > 0)
    throw std::invalid_argument(
        "simulation.integrator: 'exact' needs held or ramped inputs, but the base vibration drives the sensor "
        "filter; use 'cvode'");
  return std::make_unique<ExactZoh>(plant, sc);
}

}  // namespace piezo::sim
