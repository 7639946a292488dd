// A run written as a scope records it: vertical quantisation, noise, the vendors' layouts.
#include "scope/export.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <set>
#include <stdexcept>

#include <fmt/format.h>

#include "rng/random.hpp"

namespace piezo::scope {

namespace {

// Standard normal draws from a 64-bit Mersenne twister (Box-Muller: the same bytes on every
// standard library, which std::normal_distribution does not promise).
class Gauss {
 public:
  explicit Gauss(std::uint64_t seed) : rng_(seed) {}
  double operator()() { return rng::box_muller(rng_); }

 private:
  std::mt19937_64 rng_;
};

// Smallest value of the 1-2-5 sequence >= x (x > 0).
double one_two_five(double x) {
  double decade = std::pow(10.0, std::floor(std::log10(x)));
  for (int guard = 0; guard < 4; ++guard, decade *= 10)
    for (double m : {1.0, 2.0, 5.0})
      if (m * decade >= x * (1 - 1e-12)) return m * decade;
  return 10 * decade;
}

std::string unit_word(const std::string& unit) { return unit == "A" ? "Ampere" : "Volt"; }

std::vector<int> numbers_of(const Recording& r) {
  std::vector<int> n;
  for (const auto& c : r.channels) n.push_back(c.number);
  return n;
}

std::string join_units(const Recording& r, const char* sep) {
  std::string s;
  for (std::size_t i = 0; i < r.channels.size(); ++i) s += (i ? sep : "") + r.channels[i].unit;
  return s;
}

// Multi-channel table: header lines, then one row per sample "t<sep>v1<sep>v2...", numbers as
// `num` formats them, each row ended by `eol` (after an optional trailing separator).
template <class Time, class Num>
std::string table(const Recording& r, std::string head, char sep, bool trailing, const char* eol, Time time, Num num) {
  std::string s = std::move(head);
  s.reserve(s.size() + r.time.size() * (16 + 14 * r.channels.size()));
  for (std::size_t k = 0; k < r.time.size(); ++k) {
    s += time(k);
    for (const auto& c : r.channels) {
      s += sep;
      s += num(c.values[k]);
    }
    if (trailing) s += sep;
    s += eol;
  }
  return s;
}

std::string sci(double v, int digits) { return fmt::format("{:.{}E}", v == 0 ? 0.0 : v, digits); }

std::string decimal_comma(std::string s) {
  std::replace(s.begin(), s.end(), '.', ',');
  return s;
}

}  // namespace

void RecordSettings::validate() const {
  if (!(bits >= 4 && bits <= 16)) throw std::invalid_argument(fmt::format("scope export: bits {} outside 4..16", bits));
  if (!(divisions >= 1 && divisions <= 20 && std::isfinite(divisions)))
    throw std::invalid_argument(fmt::format("scope export: divisions {:g} outside 1..20", divisions));
  if (!(noise_lsb >= 0 && noise_lsb <= 100))
    throw std::invalid_argument(fmt::format("scope export: noise {:g} LSB outside 0..100", noise_lsb));
  for (const auto& [n, v] : per_division)
    if (!(v > 0 && std::isfinite(v)))
      throw std::invalid_argument(fmt::format("scope export: CH{} per division {:g}, expected a finite value > 0", n, v));
}

Recording record(const std::vector<double>& time, const std::vector<AnalogChannel>& channels, const RecordSettings& st) {
  st.validate();
  const std::size_t n = time.size();
  if (n < 2) throw std::invalid_argument("scope export: expected at least two samples");
  const double dt = (time.back() - time.front()) / static_cast<double>(n - 1);
  for (std::size_t k = 1; k < n; ++k)
    if (!(std::fabs(time[k] - time[k - 1] - dt) <= 1e-6 * dt))
      throw std::invalid_argument(fmt::format("scope export: the time base is not uniform at sample {} (step {:g} s, expected {:g} s)",
                                              k + 1, time[k] - time[k - 1], dt));
  Recording r;
  r.time = time;
  r.sample_interval = dt;
  std::set<int> seen;
  const double codes = std::ldexp(1.0, st.bits);
  for (const auto& a : channels) {
    if (a.number < 1 || a.number > 8 || !seen.insert(a.number).second)
      throw std::invalid_argument(fmt::format("scope export: channel number {} outside 1..8 or given twice", a.number));
    if (a.values.size() != n)
      throw std::invalid_argument(fmt::format("scope export: CH{} has {} values for {} samples", a.number, a.values.size(), n));
    RecordedChannel c;
    c.number = a.number;
    c.unit = a.unit;
    const auto [lo, hi] = std::minmax_element(a.values.begin(), a.values.end());
    const auto it = st.per_division.find(a.number);
    c.per_division = it != st.per_division.end() ? it->second : one_two_five(std::max((*hi - *lo) / 8.0, 1e-3));
    c.lsb = c.per_division * st.divisions / codes;
    // The screen centre on a fifth of a division, as a scope's offset knob sets it.
    const double step = c.per_division / 5;
    c.offset = step * std::round(0.5 * (*lo + *hi) / step);
    Gauss g(st.seed * 0x9E3779B97F4A7C15ULL + static_cast<std::uint64_t>(a.number));
    const double cmin = -codes / 2, cmax = codes / 2 - 1;
    c.values.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      double code = std::round((a.values[k] - c.offset) / c.lsb + st.noise_lsb * g());
      if (code < cmin || code > cmax) ++c.clipped;
      code = std::clamp(code, cmin, cmax);
      c.values[k] = c.offset + code * c.lsb;
    }
    r.channels.push_back(std::move(c));
  }
  std::sort(r.channels.begin(), r.channels.end(), [](const auto& x, const auto& y) { return x.number < y.number; });
  return r;
}

std::vector<std::string> export_file_names(Format f, const std::string& name, const std::vector<int>& numbers) {
  std::vector<std::string> out;
  switch (f) {
    case Format::tds:
      for (int n : numbers) out.push_back(fmt::format("F0000CH{}.CSV", n));
      return out;
    case Format::lecroy:
      for (int n : numbers) out.push_back(fmt::format("C{}--Trace--00000.csv", n));
      return out;
    case Format::siglent:
      for (int n : numbers) out.push_back(fmt::format("SDS00001_CH{}.csv", n));
      return out;
    case Format::automatic:
      throw std::invalid_argument("scope export: name a layout (plain, semicolon, tek, tds, keysight, rigol, lecroy, siglent)");
    default:
      return {fmt::format("{}.{}.csv", name, format_name(f))};
  }
}

std::vector<ExportFile> render(const Recording& r, Format f, const std::string& name) {
  const auto names = export_file_names(f, name, numbers_of(r));
  const std::size_t n = r.time.size();
  const double dt = r.sample_interval;
  std::vector<ExportFile> out;
  auto t_sci = [&](int digits) { return [&r, digits](std::size_t k) { return sci(r.time[k], digits); }; };
  switch (f) {
    case Format::plain: {
      std::string head = "time_s";
      for (const auto& c : r.channels) head += fmt::format(",CH{} [{}]", c.number, c.unit);
      out.push_back({names[0], table(r, head + "\n", ',', false, "\n", [&](std::size_t k) { return fmt::format("{:.9g}", r.time[k]); },
                                     [](double v) { return fmt::format("{:.7g}", v); })});
      break;
    }
    case Format::semicolon: {
      std::string head = "Zeit";
      for (const auto& c : r.channels) head += fmt::format(";CH{} [{}]", c.number, c.unit);
      out.push_back({names[0], table(r, head + "\r\n", ';', false, "\r\n",
                                     [&](std::size_t k) { return decimal_comma(fmt::format("{:.9g}", r.time[k])); },
                                     [](double v) { return decimal_comma(fmt::format("{:.7g}", v)); })});
      break;
    }
    case Format::tek: {
      std::string vs, vo, pa, lbl, chs;
      for (const auto& c : r.channels) {
        vs += "," + sci(c.per_division, 4);
        vo += "," + sci(c.offset, 4);
        pa += ",1";
        lbl += ",";
        chs += fmt::format(",CH{}", c.number);
      }
      std::string head = "Model,MSO54\r\nFirmware Version,1.44.3\r\nWaveform Type,ANALOG\r\nPoint Format,Y\r\n"
                         "Horizontal Units,s\r\n";
      head += fmt::format("Horizontal Scale,{}\r\n", sci(dt * static_cast<double>(n) / 10, 4));
      head += fmt::format("Horizontal Delay,{}\r\n", sci(-r.time.front(), 6));
      head += fmt::format("Sample Interval,{}\r\nRecord Length,{}\r\nGating,0.0% to 100.0%\r\n", sci(dt, 6), n);
      head += "Probe Attenuation" + pa + "\r\nVertical Units," + join_units(r, ",") + "\r\n";
      head += "Vertical Offset" + vo + "\r\nVertical Scale" + vs + "\r\nLabel" + lbl + "\r\nTIME" + chs + "\r\n";
      out.push_back({names[0], table(r, head, ',', false, "\r\n", t_sci(9), [](double v) { return fmt::format("{:.7g}", v); })});
      break;
    }
    case Format::keysight: {
      std::string h1 = "x-axis", h2 = "second";
      for (const auto& c : r.channels) {
        h1 += fmt::format(",{}", c.number);
        h2 += "," + unit_word(c.unit);
      }
      out.push_back({names[0], table(r, h1 + "\n" + h2 + "\n", ',', false, "\n", t_sci(6), [](double v) { return sci(v, 5); })});
      break;
    }
    case Format::rigol: {
      std::string h1 = "X", h2 = "Sequence";
      for (const auto& c : r.channels) {
        h1 += fmt::format(",CH{}", c.number);
        h2 += "," + unit_word(c.unit);
      }
      h1 += ",Start,Increment,\n";
      h2 += "," + sci(r.time.front(), 6) + "," + sci(dt, 6) + "\n";
      // t = Start + index * Increment: the time of sample k is exact, whatever the digits.
      out.push_back({names[0], table(r, h1 + h2, ',', true, "\n", [](std::size_t k) { return std::to_string(k); },
                                     [](double v) { return sci(v, 5); })});
      break;
    }
    case Format::tds: {
      for (std::size_t i = 0; i < r.channels.size(); ++i) {
        const auto& c = r.channels[i];
        const std::vector<std::pair<std::string, std::string>> meta = {
            {"Record Length", fmt::format("{:.6e}", static_cast<double>(n))},
            {"Sample Interval", fmt::format("{:.6e}", dt)},
            {"Trigger Point", fmt::format("{:.12e}", -r.time.front() / dt)},
            {"", ""},
            {"", ""},
            {"", ""},
            {"Source", fmt::format("CH{}", c.number)},
            {"Vertical Units", c.unit},
            {"Vertical Scale", fmt::format("{:.6e}", c.per_division)},
            {"Vertical Offset", fmt::format("{:.6e}", -c.offset)},
            {"Horizontal Units", "s"},
            {"Horizontal Scale", fmt::format("{:.6e}", dt * static_cast<double>(n) / 10)},
            {"Pt Fmt", "Y"},
            {"Yzero", "0.000000e+00"},
            {"Probe Atten", "1.000000e+00"},
            {"Model Number", "TDS2024C"},
            {"Serial Number", "C000001"},
            {"Firmware Version", "FV:v24.26"},
        };
        std::string s;
        s.reserve(n * 40);
        for (std::size_t k = 0; k < n; ++k) {
          if (k < meta.size()) s += meta[k].first + "," + meta[k].second + ",";
          else s += ",,";
          s += fmt::format(",{:.12f},{:.7g},\r\n", r.time[k], c.values[k]);
        }
        out.push_back({names[i], std::move(s)});
      }
      break;
    }
    case Format::lecroy: {
      for (std::size_t i = 0; i < r.channels.size(); ++i) {
        const auto& c = r.channels[i];
        std::string s = fmt::format("LECROYWR104Xi,38107,Waveform\r\nSegments,1,SegmentSize,{}\r\n"
                                    "Segment,TrigTime,TimeSinceSegment1\r\n#1,20-Dec-2026 10:00:00,0\r\nTime,Ampl\r\n",
                                    n);
        for (std::size_t k = 0; k < n; ++k) s += sci(r.time[k], 6) + "," + fmt::format("{:.7g}", c.values[k]) + "\r\n";
        out.push_back({names[i], std::move(s)});
      }
      break;
    }
    case Format::siglent: {
      for (std::size_t i = 0; i < r.channels.size(); ++i) {
        const auto& c = r.channels[i];
        std::string s = fmt::format("Record Length,Analog:{},\nSample Interval,Analog:{},\nVertical Units,CH{}:{},\n"
                                    "Vertical Scale,CH{}:{},\nVertical Offset,CH{}:{},\nHorizontal Units,s,\n"
                                    "Horizontal Scale,{},\nModel Number,SDS1104X-E,\nSerial Number,SDS00000000001,\n"
                                    "Software Version,8.2.6.1.37R9,\nSecond,{},\n",
                                    n, sci(dt, 2), c.number, c.unit, c.number, sci(c.per_division, 2), c.number,
                                    sci(-c.offset, 2), sci(dt * static_cast<double>(n) / 10, 2), unit_word(c.unit));
        for (std::size_t k = 0; k < n; ++k) s += sci(r.time[k], 8) + "," + fmt::format("{:.7g}", c.values[k]) + ",\n";
        out.push_back({names[i], std::move(s)});
      }
      break;
    }
    case Format::automatic:
      break;
  }
  return out;
}

}  // namespace piezo::scope
