// Classical fourth-order Runge-Kutta with a fixed step on the plant's right-hand side (the current
// clamp evaluated inside it): slow, simple and independent of CVODE, the reference for checking
// CVODE's limit corners (tests/sim_test.cpp). Steps end exactly on every output and stop time.
#include <cmath>
#include <stdexcept>

#include "sim/integrator.hpp"

namespace piezo::sim {
namespace {

class FixedRk4 final : public Integrator {
 public:
  FixedRk4(const Plant& plant, double h) : plant_(plant), h_(h) {
    if (!(h > 0.0)) throw std::invalid_argument("simulation.max_step: the rk4 reference needs a step > 0");
    if (plant.has_hysteresis())
      throw std::invalid_argument(
          "simulation.integrator: the rk4 reference does not follow the hysteresis elements' modes; use 'cvode'");
  }
  void reset(double t, const State& y, const Held& h, double, Jump) override {
    t_ = t;
    y_ = y;
    held_ = h;
  }
  void advance(double t_out, State& y) override {
    const double span = t_out - t_;
    if (span > 0.0) {
      // SimOptions::validate bounds t_end / h; this guards the conversion for any caller.
      const double steps = std::ceil(span / h_ - 1e-9);
      if (!(steps < 1e12))
        throw std::invalid_argument("simulation.max_step: the rk4 step is too small for the interval (more than 1e12 steps)");
      const long n = std::max(1L, static_cast<long>(steps));
      const double h = span / static_cast<double>(n);
      State k1, k2, k3, k4;
      for (long i = 0; i < n; ++i) {
        const double t = t_ + static_cast<double>(i) * h;
        plant_.derivatives(t, y_, held_, k1);
        plant_.derivatives(t + 0.5 * h, y_ + 0.5 * h * k1, held_, k2);
        plant_.derivatives(t + 0.5 * h, y_ + 0.5 * h * k2, held_, k3);
        plant_.derivatives(t + h, y_ + h * k3, held_, k4);
        y_ += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      }
      stats_.steps += n;
      stats_.rhs_evals += 4 * n;
      t_ = t_out;
    }
    y = y_;
  }
  IntegratorStats stats() const override { return stats_; }

 private:
  const Plant& plant_;
  double h_, t_ = 0.0;
  State y_ = State::Zero();
  Held held_;
  IntegratorStats stats_;
};

}  // namespace

std::unique_ptr<Integrator> make_fixed_rk4(const Plant& plant, double h) { return std::make_unique<FixedRk4>(plant, h); }

}  // namespace piezo::sim
