#include "reference/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace piezo::reference {

bool TriggerSignal::value(double tn) const {
  switch (kind) {
    case Kind::high: return true;
    case Kind::low: return false;
    case Kind::step: return tn >= t;
    case Kind::square: {
      if (tn < t) return false;
      if (tn >= until) return true;
      const double ph = std::fmod(tn - t, period) / period;
      return ph < duty;
    }
    case Kind::edges: {
      const auto n = std::upper_bound(times.begin(), times.end(), tn) - times.begin();
      return (n % 2) == 1;
    }
  }
  return false;
}

bool Qualifier::update(bool raw) {
  if (raw == q_) {
    count_ = 0;
  } else if (++count_ >= n_) {
    q_ = raw;
    count_ = 0;
  }
  return q_;
}

double Pwl::at(double tq) const {
  if (t.empty()) return 0.0;
  if (tq <= t.front()) return x.front();
  if (tq >= t.back()) return x.back();
  const auto i = static_cast<size_t>(std::upper_bound(t.begin(), t.end(), tq) - t.begin());
  const double a = (tq - t[i - 1]) / (t[i] - t[i - 1]);
  return x[i - 1] + a * (x[i] - x[i - 1]);
}

Triggers Generator::default_triggers(const Trapezoid& tz) {
  Triggers tr;
  tr.safety.kind = TriggerSignal::Kind::high;
  tr.charge.kind = TriggerSignal::Kind::step;
  tr.charge.t = tz.t_charge;
  tr.release.kind = TriggerSignal::Kind::step;
  tr.release.t = tz.t_charge + tz.t_lead + tz.t_hold;
  return tr;
}

Triggers TriggerSettings::resolve(const Shape& shape) const {
  Triggers t;
  if (const auto* tz = std::get_if<Trapezoid>(&shape)) t = Generator::default_triggers(*tz);
  t.qualification_samples = qualification_samples;
  if (safety) t.safety = *safety;
  if (charge) t.charge = *charge;
  if (release) t.release = *release;
  return t;
}

Generator::Generator(Shape shape, Triggers triggers, double Ts)
    : shape_(std::move(shape)),
      trig_(std::move(triggers)),
      Ts_(Ts),
      q_safety_(trig_.qualification_samples),
      q_charge_(trig_.qualification_samples),
      q_release_(trig_.qualification_samples) {
  if (auto* st = std::get_if<Step>(&shape_)) {
    phase_ = Phase::running;
    active_ = true;
    if (st->x1 != st->x0) moves_.push_back({st->t, st->x0, st->x1, st->t});
  } else if (auto* pw = std::get_if<Pwl>(&shape_)) {
    phase_ = Phase::running;
    active_ = true;
    // A move is a maximal run of non-constant segments between two plateaus.
    const auto& t = pw->t;
    const auto& x = pw->x;
    size_t i = 0;
    while (i + 1 < t.size()) {
      if (x[i + 1] == x[i]) {
        ++i;
        continue;
      }
      size_t j = i + 1;
      const double dir = x[i + 1] > x[i] ? 1.0 : -1.0;
      while (j + 1 < t.size() && (x[j + 1] - x[j]) * dir > 0) ++j;
      moves_.push_back({t[i], x[i], x[j], t[j]});
      i = j;
    }
  }
}

double Generator::sample(double t) {
  if (auto* st = std::get_if<Step>(&shape_)) return t >= st->t ? st->x1 : st->x0;
  if (auto* pw = std::get_if<Pwl>(&shape_)) return pw->at(t);
  const auto& tz = std::get<Trapezoid>(shape_);

  const bool safety = q_safety_.update(trig_.safety.value(t));
  const bool charge = q_charge_.update(trig_.charge.value(t));
  const bool release = q_release_.update(trig_.release.value(t));
  const bool charge_rise = charge && !prev_charge_, release_rise = release && !prev_release_;
  prev_charge_ = charge;
  prev_release_ = release;

  // Fig. 5.6: nothing runs until SAFETY and CHARGE are both true; CHARGE then latches (Fig. 5.8:
  // a bouncing CHARGE input does not interrupt the charge-up), RELEASE starts the tail ramp.
  if (phase_ == Phase::idle && safety && (charge_rise || charge)) {
    phase_ = Phase::charging;
    t_phase_ = t;
    moves_.push_back({t, tz.x_start, tz.x_high, t + tz.t_lead});
  }
  if ((phase_ == Phase::charging || phase_ == Phase::high) && safety && (release_rise || release)) {
    phase_ = Phase::releasing;
    t_phase_ = t;
    t_release_ = t;
    moves_.push_back({t, tz.x_high, tz.x_low, t + tz.t_tail});
  }
  active_ = phase_ != Phase::idle && safety;

  // Count-down timers as in the MCU code: x_d = (t_lead,total - t_lead,now)/t_lead,total * x_high.
  const double eps = 1e-9 * Ts_;
  switch (phase_) {
    case Phase::idle: return tz.x_start;
    case Phase::charging: {
      const double f = (t - t_phase_) / tz.t_lead;
      if (f >= 1.0 - eps) {
        phase_ = Phase::high;
        return tz.x_high;
      }
      return tz.x_start + (tz.x_high - tz.x_start) * f;
    }
    case Phase::high: return tz.x_high;
    case Phase::releasing: {
      const double f = (t - t_phase_) / tz.t_tail;
      if (f >= 1.0 - eps) {
        phase_ = Phase::low;
        return tz.x_low;
      }
      return tz.x_low + (tz.x_high - tz.x_low) * (1.0 - f);
    }
    case Phase::low: return tz.x_low;
    case Phase::running: break;
  }
  return tz.x_low;
}

}  // namespace piezo::reference
