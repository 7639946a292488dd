#include "codegen/isr_code.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include <fmt/format.h>

#include "units/quantity.hpp"

namespace piezo::codegen {

namespace {

// A float literal that reads back to the float nearest v.
std::string flit(double v) {
  std::string t = fmt::format("{:.9g}", static_cast<float>(v));
  if (t.find_first_of(".en") == std::string::npos) t += ".0";
  return t[0] == '-' ? "(" + t + "f)" : t + "f";
}

// The scenario's conversions in count space (docs/isr.md, "Conversions"). For an ideal
// converter (bits 0) the "count" is the voltage itself (lsb 1 V, no clipping).
struct Conversions {
  bool adc_ideal = false, dac_ideal = false;
  double adc_c0 = 0.0;   // ADC count at x = 0
  double adc_xpc = 0.0;  // [m/count]
  double dac_cpm = 0.0;  // DAC counts per metre of u
  double dac_c0 = 0.0;   // DAC count of 0 V command offset: count = u * cpm - c0
  long adc_max = 0, dac_max = 0;
  double dac_lsb = 1.0, dac_vmin = 0.0;
};

Conversions conversions(const chain::SignalChain& ch) {
  if (!(ch.x_max != 0.0) || !std::isfinite(ch.x_max))
    throw std::invalid_argument("chain.mapping.x_max: expected a non-zero mapping for the ISR code");
  Conversions k;
  k.adc_ideal = ch.adc.bits <= 0;
  k.dac_ideal = ch.dac.conv.bits <= 0;
  const double r = ch.divider.enabled ? ch.divider.ratio : 1.0;
  const double g = ch.sensor.enabled ? ch.sensor.gain : 1.0;
  const double off = ch.sensor.enabled ? ch.sensor.offset : 0.0;
  const double adc_lsb = k.adc_ideal ? 1.0 : (ch.adc.v_max - ch.adc.v_min) / (std::ldexp(1.0, ch.adc.bits) - 1.0);
  const double adc_vmin = k.adc_ideal ? 0.0 : ch.adc.v_min;
  // x = ((vmin + k lsb) / r - off) / g = (k - (off r - vmin) / lsb) * lsb / (r g)
  k.adc_c0 = (off * r - adc_vmin) / adc_lsb;
  k.adc_xpc = adc_lsb / (r * g);
  k.adc_max = k.adc_ideal ? 0 : (1L << ch.adc.bits) - 1;
  k.dac_lsb = k.dac_ideal ? 1.0 : (ch.dac.conv.v_max - ch.dac.conv.v_min) / (std::ldexp(1.0, ch.dac.conv.bits) - 1.0);
  k.dac_vmin = k.dac_ideal ? 0.0 : ch.dac.conv.v_min;
  // count = round(clamp((u / x_max * v_span - vmin) / lsb, 0, 2^bits - 1))
  k.dac_cpm = ch.v_span / (ch.x_max * k.dac_lsb);
  k.dac_c0 = k.dac_vmin / k.dac_lsb;
  k.dac_max = k.dac_ideal ? 0 : (1L << ch.dac.conv.bits) - 1;
  return k;
}

std::string chain_comment(const chain::SignalChain& ch, const Conversions& k) {
  std::string s;
  if (k.adc_ideal) s += " *   ADC: ideal (chain.adc.bits = 0): adc_count is the ADC input voltage [V] as a float.\n";
  else
    s += fmt::format(" *   ADC: {} bits over {:g}..{:g} V: adc_count 0..{} (the raw code).\n", ch.adc.bits, ch.adc.v_min,
                     ch.adc.v_max, k.adc_max);
  s += fmt::format(" *   divider ratio {:g}{}; sensor {:g} V/m{}, offset {:g} V.\n",
                   ch.divider.enabled ? ch.divider.ratio : 1.0, ch.divider.enabled ? "" : " (off)",
                   ch.sensor.enabled ? ch.sensor.gain : 1.0,
                   !ch.sensor.enabled ? " (off)" : ch.sensor.gain < 0 ? " (inverted probe)" : "",
                   ch.sensor.enabled ? ch.sensor.offset : 0.0);
  s += fmt::format(" *   sensed x [m] = (adc_count - {:.9g}) * {:.9g}\n", k.adc_c0, k.adc_xpc);
  s += fmt::format(" *   mapping: V_DAC = u / x_max * v_span, x_max = {:.9g} m, v_span = {:g} V.\n", ch.x_max, ch.v_span);
  if (k.dac_ideal) s += " *   DAC: ideal (chain.dac.bits = 0): the return value is the DAC voltage [V] as a float.\n";
  else
    s += fmt::format(" *   DAC: {} bits over {:g}..{:g} V: return = round(clamp(u * {:.9g} - {:.9g}, 0, {})).\n",
                     ch.dac.conv.bits, ch.dac.conv.v_min, ch.dac.conv.v_max, k.dac_cpm, k.dac_c0, k.dac_max);
  return s;
}

const char* kInfo =
    "/** What the code was generated for (read by piezo-sim --controller-c). */\n"
    "typedef struct {\n"
    "  int abi;              /* PIEZO_ISR_ABI */\n"
    "  int q31;              /* 0: float32; 1: Q31 (x_ref and the signals in Q31 of x_full_scale_m) */\n"
    "  int adc_bits;         /* 0: ideal ADC, adc_count is the ADC input [V] as a float */\n"
    "  int dac_bits;         /* 0: ideal DAC, the return value is the DAC output [V] as a float */\n"
    "  unsigned long state_bytes; /* sizeof(piezo_isr_state) */\n"
    "  float x_full_scale_m; /* Q31: a value v stands for v / 2^31 * x_full_scale_m [m]; float32: 0 */\n"
    "} piezo_isr_info;\n\n";

std::string call_order(const std::string& xref_doc, const std::string& adc_doc, const std::string& dac_doc, double Ts) {
  return fmt::format(
      " * Call order:\n"
      " *   1. piezo_isr_init(&st) once before the first sample (and again to restart the controller);\n"
      " *   2. at every ADC interrupt (every Ts = {}): read the ADC, then\n"
      " *        dac = piezo_isr_step(&st, x_ref, adc_count);\n"
      " *      and write dac to the DAC. While the controller is not running, leave the DAC where it is.\n"
      " * Arguments and result:\n"
      " *   x_ref:     {}\n"
      " *   adc_count: {}\n"
      " *   return:    {}\n",
      units::format(Ts, "s"), xref_doc, adc_doc, dac_doc);
}

// ---- float32 -------------------------------------------------------------------------------

std::vector<CFile> float_isr(const control::Controller& c, const chain::SignalChain& ch, const Conversions& k) {
  const auto fc = c.c_code_float("piezo_ctrl");
  const bool ff = c.structure() == control::Structure::feedforward;
  std::string h;
  h += "/* piezo_isr.h - the MCU's whole sample, generated by piezo-fms (float32, C99, no heap, no libm,\n"
       " * no double). The controller cascade is piezo_ctrl.h/.c: C(z) = " +
       control::printed_form(c, 9) + ".\n";
  h += " * Units: displacements in metres, voltages in volts, counts are the converters' raw codes.\n";
  h += call_order("reference displacement [m] (float)",
                  k.adc_ideal ? "ADC input voltage [V] (float; ideal ADC)" : "the ADC's raw code (int32_t)",
                  k.dac_ideal ? "DAC output voltage [V] (float; ideal DAC)"
                              : "the DAC's raw code (int32_t), rounded to nearest and clamped to its range",
                  c.sample_time());
  h += " * Conversions (from the scenario's chain):\n" + chain_comment(ch, k);
  if (ff) h += " * The controller is feed-forward: e = x_ref (adc_count is not used).\n";
  else h += " * e = x_ref - x; u = piezo_ctrl_step(e) (saturation and anti-windup inside).\n";
  h += " */\n#ifndef PIEZO_ISR_H\n#define PIEZO_ISR_H\n\n#include <stdint.h>\n\n#include \"piezo_ctrl.h\"\n\n";
  h += "#define PIEZO_ISR_ABI 1\n\n";
  h += fmt::format("typedef {} piezo_adc_count;\ntypedef {} piezo_dac_count;\n\n", k.adc_ideal ? "float" : "int32_t",
                   k.dac_ideal ? "float" : "int32_t");
  h += "/** ISR state: the controller's. */\ntypedef struct {\n  piezo_ctrl_state ctrl;\n} piezo_isr_state;\n\n";
  h += kInfo;
  h += "/** Zeroes the state. */\nvoid piezo_isr_init(piezo_isr_state *st);\n";
  h += "/** One sample: reference [m] and ADC code -> DAC code. */\n"
       "piezo_dac_count piezo_isr_step(piezo_isr_state *st, float x_ref_m, piezo_adc_count adc_count);\n";
  h += "/** The generation parameters. */\nconst piezo_isr_info *piezo_isr_describe(void);\n\n#endif /* PIEZO_ISR_H */\n";

  std::string s;
  s += "/* piezo_isr.c - generated by piezo-fms; see piezo_isr.h for units and call order. */\n";
  s += "#include \"piezo_isr.h\"\n\n";
  s += fmt::format("#define PIEZO_ISR_ADC_C0 {}  /* ADC count at x = 0 */\n", flit(k.adc_c0));
  s += fmt::format("#define PIEZO_ISR_ADC_XPC {}  /* [m] per ADC count */\n", flit(k.adc_xpc));
  s += fmt::format("#define PIEZO_ISR_DAC_CPM {}  /* DAC counts per metre of u */\n", flit(k.dac_cpm));
  s += fmt::format("#define PIEZO_ISR_DAC_C0 {}  /* DAC count offset (v_min / lsb) */\n", flit(k.dac_c0));
  if (!k.dac_ideal) s += fmt::format("#define PIEZO_ISR_DAC_MAX {}  /* 2^bits - 1 */\n", flit(static_cast<double>(k.dac_max)));
  s += "\nstatic const piezo_isr_info piezo_isr_info_v = {PIEZO_ISR_ABI, 0, " +
       fmt::format("{}, {}, sizeof(piezo_isr_state), 0.0f}};\n\n", std::max(0, ch.adc.bits), std::max(0, ch.dac.conv.bits));
  s += "const piezo_isr_info *piezo_isr_describe(void) { return &piezo_isr_info_v; }\n\n";
  s += "void piezo_isr_init(piezo_isr_state *st) { piezo_ctrl_init(&st->ctrl); }\n\n";
  s += "piezo_dac_count piezo_isr_step(piezo_isr_state *st, float x_ref_m, piezo_adc_count adc_count) {\n";
  if (ff) {
    s += "  const float e = x_ref_m;\n  (void)adc_count;\n";
  } else {
    s += "  const float x = ((float)adc_count - PIEZO_ISR_ADC_C0) * PIEZO_ISR_ADC_XPC;\n";
    s += "  const float e = x_ref_m - x;\n";
  }
  s += "  const float u = piezo_ctrl_step(&st->ctrl, e);\n";
  if (k.dac_ideal) {
    s += "  return u * PIEZO_ISR_DAC_CPM - PIEZO_ISR_DAC_C0;\n";
  } else {
    s += "  float code = u * PIEZO_ISR_DAC_CPM - PIEZO_ISR_DAC_C0;\n";
    s += "  if (code < 0.0f) code = 0.0f;\n  if (code > PIEZO_ISR_DAC_MAX) code = PIEZO_ISR_DAC_MAX;\n";
    s += "  return (piezo_dac_count)(code + 0.5f);\n";
  }
  s += "}\n";
  return {{"piezo_ctrl.h", fc.header}, {"piezo_ctrl.c", fc.source}, {"piezo_isr.h", h}, {"piezo_isr.c", s}};
}

// ---- Q31 -----------------------------------------------------------------------------------

// A constant as m * 2^-s with |m| < 2^31 and 1 <= s <= 62, s as large as fits.
struct Fixed {
  std::int64_t m = 0;
  int s = 1;
};
Fixed fixed(double v, const std::string& what) {
  if (!std::isfinite(v)) throw std::invalid_argument(what + ": not finite");
  if (v == 0.0) return {0, 1};
  Fixed f;
  for (int s = 62; s >= 1; --s) {
    const double m = std::round(std::ldexp(v, s));
    if (std::fabs(m) <= 2147483647.0) return {static_cast<std::int64_t>(m), s};
  }
  throw std::invalid_argument(fmt::format("{} = {:g}: too large for the Q31 code (at most 2^30)", what, v));
}
std::string mul(const Fixed& f, const std::string& x) {
  return fmt::format("piezo_q31_mul({}L, {}, {})", f.m, f.s, x);
}

std::vector<CFile> q31_isr(const control::Controller& c, const chain::SignalChain& ch, const Conversions& k) {
  if (k.adc_ideal || k.dac_ideal)
    throw std::invalid_argument(
        "C format q31: needs quantised converters (chain.adc.bits and chain.dac.bits > 0); use float for ideal ones");
  const double fs = q31_full_scale(c, ch);
  const double q = std::ldexp(1.0, 31) / fs;  // Q31 units per metre
  const bool ff = c.structure() == control::Structure::feedforward;
  const auto& secs = c.sections();
  const std::size_t n = secs.size();
  const int d = c.delay_samples();
  const auto& sat = c.saturation();
  auto q31_const = [&](double metres) {
    const double v = std::clamp(std::round(metres * q), -2147483648.0, 2147483647.0);
    return fmt::format("(int32_t){}L", static_cast<long long>(v));
  };
  std::string h;
  h += "/* piezo_isr.h - the MCU's whole sample in Q31 fixed point, generated by piezo-fms (C99, no heap, no\n"
       " * libm, no floating point in the sample: 32-bit signals, 64-bit products, saturating sums).\n"
       " * C(z) = " + control::printed_form(c, 9) + ".\n";
  h += fmt::format(" * Q31: a signal value v stands for v / 2^31 * {:g} m (PIEZO_ISR_X_FS_M); coefficients are\n"
                   " * m * 2^-s with a 32-bit m. Every sum saturates to [-2^31, 2^31 - 1]; products round to nearest.\n",
                   fs);
  h += call_order(fmt::format("reference displacement in Q31 (x_ref_m / {:g} * 2^31, int32_t)", fs),
                  "the ADC's raw code (int32_t)",
                  "the DAC's raw code (int32_t), rounded to nearest and clamped to its range", c.sample_time());
  h += " * Conversions (from the scenario's chain):\n" + chain_comment(ch, k);
  h += " */\n#ifndef PIEZO_ISR_H\n#define PIEZO_ISR_H\n\n#include <stdint.h>\n\n#define PIEZO_ISR_ABI 1\n";
  h += fmt::format("#define PIEZO_ISR_X_FS_M {}  /* Q31 full scale [m] (documentation; not used in the sample) */\n\n",
                   flit(fs));
  h += "typedef int32_t piezo_q31;\ntypedef int32_t piezo_adc_count;\ntypedef int32_t piezo_dac_count;\n\n";
  h += "/** ISR state: per section the two transposed-direct-form-II states and the last output (Q31). */\n";
  h += fmt::format("typedef struct {{\n  piezo_q31 s[{}][3];\n  piezo_q31 delay_line[{}];\n  int delay_pos;\n"
                   "  int saturated; /* 1 if the last step clipped u */\n}} piezo_isr_state;\n\n",
                   n ? n : 1, d ? d : 1);
  h += kInfo;
  h += "/** Zeroes the state. */\nvoid piezo_isr_init(piezo_isr_state *st);\n";
  h += "/** One sample: reference (Q31) and ADC code -> DAC code. */\n"
       "piezo_dac_count piezo_isr_step(piezo_isr_state *st, piezo_q31 x_ref_m, piezo_adc_count adc_count);\n";
  h += "/** The generation parameters. */\nconst piezo_isr_info *piezo_isr_describe(void);\n\n#endif /* PIEZO_ISR_H */\n";

  std::string s;
  s += "/* piezo_isr.c - generated by piezo-fms (Q31); see piezo_isr.h for units and call order. */\n";
  s += "#include \"piezo_isr.h\"\n\n";
  s += "static int32_t piezo_q31_sat(int64_t v) {\n"
       "  return v > (int64_t)INT32_MAX ? INT32_MAX : v < (int64_t)INT32_MIN ? INT32_MIN : (int32_t)v;\n}\n";
  s += "/* v / 2^sh rounded to nearest (ties away from zero), 1 <= sh <= 62, without shifting a negative value. */\n"
       "static int64_t piezo_q31_rsh(int64_t v, int sh) {\n"
       "  const int64_t half = (int64_t)1 << (sh - 1);\n"
       "  return v >= 0 ? (v + half) >> sh : -((-v + half) >> sh);\n}\n";
  s += "/* (m * 2^-sh) * x */\nstatic int64_t piezo_q31_mul(int64_t m, int sh, int32_t x) { return piezo_q31_rsh(m * x, sh); }\n\n";
  s += fmt::format("static const piezo_isr_info piezo_isr_info_v = {{PIEZO_ISR_ABI, 1, {}, {}, sizeof(piezo_isr_state), "
                   "PIEZO_ISR_X_FS_M}};\n\n",
                   ch.adc.bits, ch.dac.conv.bits);
  s += "const piezo_isr_info *piezo_isr_describe(void) { return &piezo_isr_info_v; }\n\n";
  s += fmt::format("void piezo_isr_init(piezo_isr_state *st) {{\n  int i, j;\n"
                   "  for (i = 0; i < {}; ++i) for (j = 0; j < 3; ++j) st->s[i][j] = 0;\n"
                   "  for (i = 0; i < {}; ++i) st->delay_line[i] = 0;\n  st->delay_pos = 0;\n  st->saturated = 0;\n}}\n\n",
                   n ? n : 1, d ? d : 1);
  // The cascade, term for term as control::Controller::step().
  const bool any_int = std::any_of(secs.begin(), secs.end(), [](const control::Section& x) { return x.integrating(); });
  s += "/* The cascade; freeze: hold the integrating sections (anti-windup); commit: update the state. */\n"
       "static piezo_q31 piezo_isr_run(piezo_isr_state *st, piezo_q31 e, int freeze, int commit) {\n";
  s += fmt::format("  piezo_q31 w = piezo_q31_sat({});\n", mul(fixed(c.gain(), "controller gain"), "e"));
  if (n) s += "  piezo_q31 y, s0, s1;\n";
  if (!any_int) s += "  (void)freeze;\n";
  if (!n) s += "  (void)st;\n  (void)commit;\n";
  for (std::size_t i = 0; i < n; ++i) {
    const auto& x = secs[i];
    const std::string nm = fmt::format("controller.sections[{}]", i);
    auto term = [&](double cb, double ca, const std::string& tail) {
      std::string t;
      if (cb != 0.0) t += mul(fixed(cb, nm + ".b"), "w");
      if (ca != 0.0) t += (t.empty() ? "-" : " - ") + mul(fixed(ca, nm + ".a"), "y");
      if (!tail.empty()) t += (t.empty() ? "" : " + ") + tail;
      return t.empty() ? std::string("0") : t;
    };
    s += fmt::format("  /* section {} ({}) */\n", i, x.label.empty() ? "section" : x.label);
    s += fmt::format("  y = piezo_q31_sat({});\n", term(x.b[0], 0.0, fmt::format("(int64_t)st->s[{}][0]", i)));
    if (x.integrating()) s += fmt::format("  if (freeze) y = st->s[{}][2];\n", i);
    s += fmt::format("  s0 = piezo_q31_sat({});\n", term(x.b[1], x.a[1], fmt::format("(int64_t)st->s[{}][1]", i)));
    s += fmt::format("  s1 = piezo_q31_sat({});\n", term(x.b[2], x.a[2], ""));
    s += fmt::format("  if (commit) {{ st->s[{0}][0] = s0; st->s[{0}][1] = s1; st->s[{0}][2] = y; }}\n", i);
    s += "  w = y;\n";
  }
  s += "  return w;\n}\n\n";
  // ADC -> x (Q31): x = (count * A - A0) / 2^sa
  const Fixed A = fixed(k.adc_xpc * q, "ADC scale");
  const double a0 = std::round(k.adc_c0 * static_cast<double>(A.m));
  const Fixed D = fixed(k.dac_cpm / q, "DAC scale");
  const double d0 = std::round(std::ldexp(k.dac_c0, D.s));
  if (std::fabs(a0) > 4e18 || std::fabs(d0) > 4e18)
    throw std::invalid_argument("chain: the ADC or DAC offset is too large for the Q31 code");
  s += "piezo_dac_count piezo_isr_step(piezo_isr_state *st, piezo_q31 x_ref_m, piezo_adc_count adc_count) {\n";
  if (ff) {
    s += "  const piezo_q31 e = x_ref_m;\n  (void)adc_count;\n";
  } else {
    s += fmt::format("  /* sensed x = (adc_count - {:.9g}) * {:.9g} m, in Q31 */\n", k.adc_c0, k.adc_xpc);
    s += fmt::format("  const piezo_q31 x = piezo_q31_sat(piezo_q31_rsh((int64_t)adc_count * {}L - ({}LL), {}));\n", A.m,
                     static_cast<long long>(a0), A.s);
    s += "  const piezo_q31 e = piezo_q31_sat((int64_t)x_ref_m - x);\n";
  }
  std::string sat_test;
  if (sat.min) sat_test += "u < " + q31_const(*sat.min);
  if (sat.max) sat_test += (sat_test.empty() ? "" : " || ") + std::string("u > ") + q31_const(*sat.max);
  s += "  piezo_q31 u;\n  int64_t code;\n";
  if (sat_test.empty()) {
    s += "  st->saturated = 0;\n  u = piezo_isr_run(st, e, 0, 1);\n";
  } else {
    s += "  u = piezo_isr_run(st, e, 0, 0);\n";
    s += fmt::format("  st->saturated = ({}) ? 1 : 0;\n", sat_test);
    if (sat.anti_windup) s += "  if (st->saturated) u = piezo_isr_run(st, e, 1, 1); else (void)piezo_isr_run(st, e, 0, 1);\n";
    else s += "  (void)piezo_isr_run(st, e, 0, 1);\n";
    if (sat.min) s += fmt::format("  if (u < {0}) u = {0};\n", q31_const(*sat.min));
    if (sat.max) s += fmt::format("  if (u > {0}) u = {0};\n", q31_const(*sat.max));
  }
  if (d > 0)
    s += fmt::format("  {{\n    const piezo_q31 now = u;\n    u = st->delay_line[st->delay_pos];\n"
                     "    st->delay_line[st->delay_pos] = now;\n    st->delay_pos = (st->delay_pos + 1) % {};\n  }}\n",
                     d);
  s += fmt::format("  /* DAC code = round(clamp(u * {:.9g} - {:.9g}, 0, {})) with u in metres */\n", k.dac_cpm, k.dac_c0,
                   k.dac_max);
  s += fmt::format("  code = piezo_q31_rsh((int64_t)u * {}L - ({}LL), {});\n", D.m, static_cast<long long>(d0), D.s);
  s += fmt::format("  if (code < 0) code = 0;\n  if (code > {0}) code = {0};\n  return (piezo_dac_count)code;\n}}\n",
                   k.dac_max);
  return {{"piezo_isr.h", h}, {"piezo_isr.c", s}};
}

}  // namespace

const char* format_name(CFormat f) { return f == CFormat::q31 ? "q31" : "float"; }

CFormat parse_format(const std::string& name) {
  if (name == "float") return CFormat::float32;
  if (name == "q31") return CFormat::q31;
  throw std::invalid_argument(fmt::format("C format: expected float or q31, got '{}'", name));
}

std::vector<std::string> isr_file_names(CFormat f) {
  if (f == CFormat::q31) return {"piezo_isr.h", "piezo_isr.c"};
  return {"piezo_ctrl.h", "piezo_ctrl.c", "piezo_isr.h", "piezo_isr.c"};
}

double q31_full_scale(const control::Controller& c, const chain::SignalChain& ch) {
  const Conversions k = conversions(ch);
  double m = std::fabs(ch.x_max);
  if (!k.adc_ideal) {
    m = std::max(m, std::fabs(k.adc_c0 * k.adc_xpc));
    m = std::max(m, std::fabs((static_cast<double>(k.adc_max) - k.adc_c0) * k.adc_xpc));
  }
  if (c.saturation().min) m = std::max(m, std::fabs(*c.saturation().min));
  if (c.saturation().max) m = std::max(m, std::fabs(*c.saturation().max));
  return std::ldexp(1.0, static_cast<int>(std::ceil(std::log2(4.0 * m))));
}

std::vector<CFile> isr_code(const control::Controller& c, const chain::SignalChain& chain, CFormat f) {
  const Conversions k = conversions(chain);
  return f == CFormat::q31 ? q31_isr(c, chain, k) : float_isr(c, chain, k);
}

}  // namespace piezo::codegen
