// A capture made ready for identification: edge, window, SI channels, noise floors.
#include "identify/measurement.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>

#include <fmt/format.h>

#include "identify/edge.hpp"
#include "scope/time_base.hpp"
#include "units/quantity.hpp"

namespace piezo::identify {

namespace {

std::string files_of(const scope::Capture& c) {
  std::string s;
  for (const auto& f : c.files) s += (s.empty() ? "" : ", ") + f;
  return s.empty() ? std::string("capture") : s;
}

struct Stats {
  double mean = 0, std = 0;
};

Stats stats(const std::vector<double>& v, std::size_t begin, std::size_t end) {
  Stats s;
  if (end <= begin) return s;
  double sum = 0;
  for (std::size_t k = begin; k < end; ++k) sum += v[k];
  s.mean = sum / static_cast<double>(end - begin);
  double ss = 0;
  for (std::size_t k = begin; k < end; ++k) ss += (v[k] - s.mean) * (v[k] - s.mean);
  s.std = end - begin > 1 ? std::sqrt(ss / static_cast<double>(end - begin - 1)) : 0.0;
  return s;
}

/// Smallest non-zero step between consecutive samples: the quantisation step of a quantised
/// record (a multiple of it at worst), a tiny value for an unquantised one.
double smallest_step(const std::vector<double>& v, std::size_t begin, std::size_t end) {
  double lsb = HUGE_VAL;
  for (std::size_t k = begin + 1; k < end; ++k) {
    const double d = std::fabs(v[k] - v[k - 1]);
    if (d > 0 && d < lsb) lsb = d;
  }
  return std::isfinite(lsb) ? lsb : 0.0;
}

}  // namespace

void ChannelMap::validate() const {
  if (input.empty()) throw std::invalid_argument("input: a channel name is required (e.g. CH2)");
  if (displacement.empty() && current.empty())
    throw std::invalid_argument("nothing to fit: neither a displacement nor a current channel is given");
  if (!displacement.empty() && !(std::isfinite(sensor_gain) && sensor_gain >= 1e-3 && sensor_gain <= 1e9))
    throw std::invalid_argument(fmt::format(
        "sensor-gain: expected a gain between 1 nV/um and 1 kV/um such as 8mV/um, got {:g} V/m", sensor_gain));
  if (!input.empty() && input == displacement) throw std::invalid_argument("input and displacement name the same channel");
  if (!input.empty() && input == current) throw std::invalid_argument("input and current name the same channel");
  if (!displacement.empty() && displacement == current)
    throw std::invalid_argument("displacement and current name the same channel");
  if (offset && !std::isfinite(*offset)) throw std::invalid_argument("offset: expected a finite voltage or auto");
  if (!(std::isfinite(pre_edge) && pre_edge >= 0)) throw std::invalid_argument("pre_edge: expected a time >= 0");
  if (input_smoothing && !(std::isfinite(*input_smoothing) && *input_smoothing >= 0))
    throw std::invalid_argument("input-smoothing: expected auto or a time >= 0");
  if (window_start && window_end && !(*window_start < *window_end))
    throw std::invalid_argument(fmt::format("window: the start {} is not before the end {}", units::format(*window_start, "s"),
                                            units::format(*window_end, "s")));
}

namespace {

// "row 123" of the file when the capture knows its rows, else "sample 123" (1-based).
std::string row_of(const scope::Capture& c, std::size_t index) {
  return c.first_row ? fmt::format("row {}", c.first_row + index) : fmt::format("sample {}", index + 1);
}

// The time-base checks (repeated or decreasing stamps, gaps, jitter). Returns the capture cut
// to the contiguous stretch that holds the falling edge when the map allows gaps and there are
// some; nullopt when the whole capture is used.
std::optional<scope::Capture> check_time_base(const scope::Capture& cap, const ChannelMap& map, const std::string& where,
                                              std::vector<std::string>& warnings) {
  const scope::TimeBase tb = scope::analyse_time_base(cap.time);
  if (tb.non_increasing) {
    const std::size_t i = tb.non_increasing;
    throw std::invalid_argument(fmt::format("{}: {}: time {} s {} {} s of the sample before, expected strictly increasing time",
                                            where, row_of(cap, i), cap.time[i],
                                            cap.time[i] == cap.time[i - 1] ? "repeats" : "is before", cap.time[i - 1]));
  }
  std::vector<scope::TimeGap> big;
  std::size_t small = 0;
  for (const auto& g : tb.gaps) {
    if (g.missing > scope::kMaxMissingSamples) big.push_back(g);
    else ++small;
  }
  if (small > 0)
    warnings.push_back(fmt::format("{}: the time base misses samples at {} place(s) (steps of up to {} nominal intervals): "
                                   "they are fitted as they are",
                                   where, small, 1 + static_cast<int>(scope::kMaxMissingSamples)));
  if (tb.jitter > scope::kMaxJitter)
    warnings.push_back(fmt::format("{}: the sample interval jitters by {:.2g} % (robust spread of the steps around {}): "
                                   "the model is run at the stamps as they are",
                                   where, 100 * tb.jitter, units::format(tb.interval, "s")));
  if (big.empty()) return std::nullopt;
  if (!map.allow_gaps) {
    const auto& g = big.front();
    throw std::invalid_argument(fmt::format(
        "{}: {}: time jumps from {} to {} ({:.0f} samples of {} missing{}), expected a uniform time base; allow_gaps fits "
        "only the contiguous stretch that holds the falling edge",
        where, row_of(cap, g.index), units::format(g.t_before, "s"), units::format(g.t_after, "s"), g.missing,
        units::format(tb.interval, "s"), big.size() > 1 ? fmt::format(", the first of {} gaps", big.size()) : ""));
  }
  // The stretch that holds the 50 % crossing of the drive.
  const scope::Channel* vin = cap.find(map.input);
  if (!vin)
    throw std::invalid_argument(fmt::format("{}: no channel '{}' for the input (the capture has {})", where, map.input,
                                            cap.channel_list()));
  const FallingEdge e = find_falling_edge(vin->values);
  const std::size_t at = e.found ? e.half : 0;
  std::size_t b = 0, end = cap.time.size();
  for (const auto& g : big) {
    if (g.index <= at) b = g.index;
    else end = std::min(end, g.index);
  }
  scope::Capture cut;
  cut.files = cap.files;
  cut.format = cap.format;
  cut.model = cap.model;
  cut.metadata = cap.metadata;
  cut.sample_interval = tb.interval;
  cut.first_row = cap.first_row ? cap.first_row + b : 0;
  cut.time.assign(cap.time.begin() + static_cast<std::ptrdiff_t>(b), cap.time.begin() + static_cast<std::ptrdiff_t>(end));
  cut.record_length = cut.time.size();
  for (const auto& ch : cap.channels) {
    scope::Channel c = ch;
    c.values.assign(ch.values.begin() + static_cast<std::ptrdiff_t>(b), ch.values.begin() + static_cast<std::ptrdiff_t>(end));
    cut.channels.push_back(std::move(c));
  }
  warnings.push_back(fmt::format("{}: the time base has {} gap(s) of more than {:.0f} samples (gaps allowed): the fit uses "
                                 "only {} to {} ({} .. {}, {} samples), the stretch that holds the falling edge",
                                 where, big.size(), scope::kMaxMissingSamples, row_of(cap, b), row_of(cap, end - 1),
                                 units::format(cap.time[b], "s"), units::format(cap.time[end - 1], "s"), end - b));
  return cut;
}

}  // namespace

namespace {

/// The channels of the three roles, each a channel of its own holding plausible values.
struct Roles {
  const scope::Channel* vin = nullptr;
  const scope::Channel* xch = nullptr;
  const scope::Channel* ich = nullptr;
};

Roles find_roles(const scope::Capture& cap, const ChannelMap& map, const std::string& where) {
  auto find = [&](const std::string& name, const char* what) -> const scope::Channel& {
    const scope::Channel* ch = cap.find(name);
    if (!ch)
      throw std::invalid_argument(
          fmt::format("{}: no channel '{}' for the {} (the capture has {})", where, name, what, cap.channel_list()));
    return *ch;
  };
  const scope::Channel& vin = find(map.input, "input");
  const scope::Channel* xch = map.displacement.empty() ? nullptr : &find(map.displacement, "displacement");
  const scope::Channel* ich = map.current.empty() ? nullptr : &find(map.current, "current");
  auto twice = [&](const scope::Channel* a, const scope::Channel* b, const char* ra, const char* rb) {
    if (a && a == b)
      throw std::invalid_argument(fmt::format("{}: channel '{}' is given as the {} and as the {}: each role needs its own channel",
                                              where, a->name, ra, rb));
  };
  twice(&vin, xch, "input", "displacement");
  twice(&vin, ich, "input", "current");
  twice(xch, ich, "displacement", "current");
  // Values no scope channel of this set-up can hold (an overflowed cell, a wrong unit).
  auto plausible = [&](const scope::Channel& ch, double limit, double gain, double offset, const char* what) {
    for (std::size_t k = 0; k < ch.values.size(); ++k) {
      const double si = (ch.values[k] - offset) / gain;
      if (!(std::fabs(si) <= limit))
        throw std::invalid_argument(fmt::format("{}: channel {} at t = {} (sample {}) reads {:g}, i.e. {}: beyond any plausible {} (|{}| <= {})",
                                                where, ch.alias.empty() || ch.alias == ch.name ? ch.name : ch.name + " (" + ch.alias + ")",
                                                units::format(cap.time[k], "s"), k + 1, ch.values[k],
                                                units::format(si, what[0] == 'd' ? "m" : what[0] == 'c' ? "A" : "V"), what,
                                                what[0] == 'd' ? "x" : what[0] == 'c' ? "I" : "V",
                                                units::format(limit, what[0] == 'd' ? "m" : what[0] == 'c' ? "A" : "V")));
    }
  };
  plausible(vin, 1e5, 1.0, 0.0, "drive voltage");
  if (xch) plausible(*xch, 1.0, map.invert ? -map.sensor_gain : map.sensor_gain, map.offset.value_or(0.0), "displacement");
  if (ich) plausible(*ich, 1e5, 1.0, 0.0, "current");
  return {&vin, xch, ich};
}

/// The falling edge of the drive: level and noise from robust statistics, the edge a sustained
/// departure (identify/edge.hpp), so that quantisation flicker and spikes before it do not count.
/// Sets the edge time and the levels of m.
FallingEdge locate_edge(const scope::Capture& cap, const std::vector<double>& v, const ChannelMap& map,
                        const std::string& where, Measurement& m) {
  const FallingEdge edge = find_falling_edge(v);
  const double v_low = edge.low;
  const double level = edge.level.median;
  const double drop = edge.drop;
  const double scale = std::max(std::fabs(level), std::fabs(v_low));
  if (!edge.found || !(drop > 0.1 * scale) || !(drop > 0))
    throw std::invalid_argument(fmt::format(
        "{}: no falling edge on {}: it starts at {} and its lowest value is {} (expected a drop of at least 10 %)", where,
        map.input, units::format(level, "V"), units::format(v_low, "V")));
  const std::size_t k50 = edge.half;
  const double tol = edge.tolerance;
  const std::size_t ke = edge.start;
  // The model starts at rest: the capture must hold the level before the edge (at least 10
  // samples, its trend over them, spikes removed by a median of 3, within 2 % of the drop),
  // not start during the edge.
  {
    double trend = HUGE_VAL;
    if (ke >= 10) {
      // Least-squares slope of the despiked samples before the edge, times their span.
      auto despiked = [&](std::size_t k) {
        if (k == 0 || k + 1 >= ke) return v[k];
        return std::max(std::min(v[k - 1], v[k]), std::min(std::max(v[k - 1], v[k]), v[k + 1]));
      };
      const double nk = static_cast<double>(ke), kmean = 0.5 * (nk - 1);
      double sy = 0, sxy = 0, sxx = 0;
      for (std::size_t k = 0; k < ke; ++k) sy += despiked(k);
      const double ymean = sy / nk;
      for (std::size_t k = 0; k < ke; ++k) {
        const double dx = static_cast<double>(k) - kmean;
        sxy += dx * (despiked(k) - ymean);
        sxx += dx * dx;
      }
      trend = std::fabs(sxy / sxx) * (nk - 1);
    }
    if (ke < 10 || !(trend <= 0.02 * drop))
      throw std::invalid_argument(fmt::format(
          "{}: the capture starts during the falling edge of {} (at {}): the fit needs the actuator at rest before the "
          "edge; record at least 10 samples before it",
          where, map.input, units::format(cap.time.front(), "s")));
  }
  m.t_edge = cap.time[ke];
  m.v_high = level;
  m.v_low = v_low;
  return edge;
}

/// The fit window [i0, i1) of the capture (map's window or the edge less pre_edge to the end);
/// copies its time base and drive into m.
std::pair<std::size_t, std::size_t> cut_window(const scope::Capture& cap, const std::vector<double>& v, const ChannelMap& map,
                                               const std::string& where, Measurement& m) {
  const double t_first = cap.time.front(), t_last = cap.time.back();
  const double w0 = map.window_start.value_or(std::max(t_first, m.t_edge - map.pre_edge));
  const double w1 = map.window_end.value_or(t_last);
  if (!(w0 < w1))
    throw std::invalid_argument(fmt::format("{}: window {} : {} starts after it ends (the edge starts at {})", where,
                                            units::format(w0, "s"), units::format(w1, "s"), units::format(m.t_edge, "s")));
  if (w0 < t_first - 1e-12 * (t_last - t_first) || w1 > t_last + 1e-12 * (t_last - t_first))
    throw std::invalid_argument(fmt::format("{}: window {} : {} {} the capture ({} : {})", where, units::format(w0, "s"),
                                            units::format(w1, "s"),
                                            w1 <= t_first || w0 >= t_last ? "lies outside" : "reaches beyond",
                                            units::format(t_first, "s"), units::format(t_last, "s")));
  const auto i0 = static_cast<std::size_t>(std::lower_bound(cap.time.begin(), cap.time.end(), w0) - cap.time.begin());
  const auto i1 = static_cast<std::size_t>(std::upper_bound(cap.time.begin(), cap.time.end(), w1) - cap.time.begin());
  if (i1 < i0 + 10)
    throw std::invalid_argument(fmt::format("{}: window {} : {} holds {} samples; at least 10 are needed", where,
                                            units::format(w0, "s"), units::format(w1, "s"), i1 - i0));
  if (!(m.t_edge >= cap.time[i0]) || m.t_edge > cap.time[i1 - 1])
    m.warnings.push_back(fmt::format(
        "{}: the window starts {} after the falling edge: the model starts from rest at the window's first sample", where,
        units::format(cap.time[i0] - m.t_edge, "s")));
  m.window_start = cap.time[i0];
  m.window_end = cap.time[i1 - 1];
  m.t.assign(cap.time.begin() + static_cast<std::ptrdiff_t>(i0), cap.time.begin() + static_cast<std::ptrdiff_t>(i1));
  m.drive.t = m.t;
  m.drive.v.assign(v.begin() + static_cast<std::ptrdiff_t>(i0), v.begin() + static_cast<std::ptrdiff_t>(i1));
  m.drive.hold = reference::DriveHold::linear;
  return {i0, i1};
}

/// De-quantises the drive: a moving average over one step period of the staircase on the edge
/// (or the map's input smoothing).
void smooth_drive(const scope::Capture& cap, const std::vector<double>& v, const ChannelMap& map, const FallingEdge& edge,
                  const std::string& where, Measurement& m) {
  const std::size_t n = cap.time.size();
  const double v_low = edge.low, tol = edge.tolerance;
  const std::size_t k50 = edge.half, ke = edge.start;
  const double dt = (cap.time.back() - cap.time.front()) / static_cast<double>(n - 1);
  m.input_lsb = smallest_step(v, 0, n);
  double width = 0;
  if (map.input_smoothing) {
    width = *map.input_smoothing;
  } else if (m.input_lsb > 0) {
    std::size_t k_end = k50;
    while (k_end + 1 < n && v[k_end] > v_low + tol) ++k_end;
    std::size_t changes = 0;
    for (std::size_t k = ke + 1; k <= k_end; ++k) changes += v[k] != v[k - 1];
    const double period = changes > 0 ? (cap.time[k_end] - cap.time[ke]) / static_cast<double>(changes) : 0.0;
    if (period >= 2 * dt) width = period;
  }
  if (width > 0.1 * (m.window_end - m.window_start))
    throw std::invalid_argument(fmt::format("{}: input smoothing {} is longer than a tenth of the window ({}): it would "
                                            "erase the edge",
                                            where, units::format(width, "s"), units::format(m.window_end - m.window_start, "s")));
  const auto half = static_cast<std::size_t>(std::llround(0.5 * width / dt));
  m.smoothing.given = map.input_smoothing ? units::format(*map.input_smoothing, "s") : "auto";
  m.smoothing.used = half > 0 ? units::format(static_cast<double>(2 * half + 1) * dt, "s") : "none";
  if (half > 0) {
    m.input_smoothing = static_cast<double>(2 * half + 1) * dt;
    const std::vector<double> raw = m.drive.v;
    const std::size_t nw = raw.size();
    std::vector<double> prefix(nw + 1, 0.0);
    for (std::size_t k = 0; k < nw; ++k) prefix[k + 1] = prefix[k] + raw[k];
    for (std::size_t k = 0; k < nw; ++k) {
      const std::size_t a = k >= half ? k - half : 0, b = std::min(nw, k + half + 1);
      m.drive.v[k] = (prefix[b] - prefix[a]) / static_cast<double>(b - a);
    }
  }
}

/// A measured channel in SI over the window [i0, i1), its noise floor from the n_pre samples
/// before the edge (the whole capture's, not only the window's).
MeasuredChannel measure(const scope::Channel& ch, const std::string& name, const char* role, const char* unit, double gain,
                        double offset, std::size_t i0, std::size_t i1, std::size_t n_pre, const std::string& where,
                        Measurement& m) {
  MeasuredChannel mc;
  mc.name = name;
  mc.role = role;
  mc.unit = unit;
  mc.values.resize(i1 - i0);
  for (std::size_t k = i0; k < i1; ++k) mc.values[k - i0] = (ch.values[k] - offset) / gain;
  std::vector<double> si(ch.values.size());
  for (std::size_t k = 0; k < si.size(); ++k) si[k] = (ch.values[k] - offset) / gain;
  mc.pre_edge_samples = n_pre;
  mc.pre_edge_std = stats(si, 0, n_pre).std;
  mc.lsb = smallest_step(si, 0, si.size());
  mc.sigma = std::max(mc.pre_edge_std, mc.lsb / std::sqrt(12.0));
  if (n_pre < 20)
    m.warnings.push_back(fmt::format("{}: only {} samples before the falling edge: the noise floor of {} is {}", where,
                                     n_pre, name, n_pre < 2 ? "taken from its quantisation step" : "uncertain"));
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (double y : mc.values) lo = std::min(lo, y), hi = std::max(hi, y);
  if (!(mc.sigma > 0)) {
    mc.sigma = 1e-6 * std::max(hi - lo, 1e-300);
    m.warnings.push_back(fmt::format("{}: {} shows no noise and no quantisation step: weighted with 1e-6 of its range", where, name));
  }
  if (!(hi - lo > 10 * mc.sigma))
    throw std::invalid_argument(fmt::format("{}: {} ({}) does not move inside the window: its range {} {} is within "
                                            "10 noise sigma",
                                            where, name, role, fmt::format("{:.3g}", hi - lo), unit));
  return mc;
}

}  // namespace

Measurement prepare(const scope::Capture& whole, const ChannelMap& map) {
  map.validate();
  const std::string where = files_of(whole);
  if (whole.time.size() < 10)
    throw std::invalid_argument(fmt::format("{}: {} samples; at least 10 are needed for a fit", where, whole.time.size()));
  std::vector<std::string> time_warnings;
  const std::optional<scope::Capture> stretch = check_time_base(whole, map, where, time_warnings);
  const scope::Capture& cap = stretch ? *stretch : whole;
  const std::size_t n = cap.time.size();
  if (n < 10)
    throw std::invalid_argument(fmt::format("{}: the stretch that holds the falling edge has {} samples; at least 10 are needed for a fit", where, n));
  const Roles roles = find_roles(cap, map, where);

  Measurement m;
  m.files = cap.files;
  const std::string layout(scope::format_name(whole.format));
  m.format = {whole.format_detected ? "auto" : layout, layout};
  m.input = map.input;
  m.warnings = std::move(time_warnings);
  const auto& v = roles.vin->values;
  const FallingEdge edge = locate_edge(cap, v, map, where, m);
  const auto [i0, i1] = cut_window(cap, v, map, where, m);
  smooth_drive(cap, v, map, edge, where, m);
  m.drive.at = map.input_at;

  // Samples before the edge (the whole capture's, not only the window's) give the noise floor.
  const auto n_pre = static_cast<std::size_t>(std::lower_bound(cap.time.begin(), cap.time.end(), m.t_edge) - cap.time.begin());
  if (roles.xch) {
    const double gain = map.invert ? -map.sensor_gain : map.sensor_gain;
    m.offset_auto = !map.offset.has_value();
    m.displacement = measure(*roles.xch, map.displacement, "displacement", "m", gain, map.offset.value_or(0.0), i0, i1, n_pre, where, m);
  }
  if (roles.ich) m.current = measure(*roles.ich, map.current, "current", "A", 1.0, 0.0, i0, i1, n_pre, where, m);
  return m;
}

}  // namespace piezo::identify
