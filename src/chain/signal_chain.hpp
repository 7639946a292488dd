#pragma once
/// @file signal_chain.hpp
/// The analog and converter stages around the actuator (dissertation ch. 5.2, 6.1; Fig. 5.4):
/// DAC -> optional level shift -> amplifier -> R_damp -> actuator -> sensor -> divider -> ADC.
/// Every stage can be switched off (then it passes its input through unchanged).

#include <cstdint>
#include <utility>
#include <vector>

namespace piezo::chain {

/// One point of an amplifier's V-I envelope (ch. 7.1, Fig. 7.1(a), 7.6): at output voltage v the
/// amplifier sources at most i_source and sinks at most i_sink (magnitudes, > 0).
struct EnvelopePoint {
  double v = 0.0, i_source = 40.0, i_sink = 25.0;
  bool operator==(const EnvelopePoint&) const = default;
};

/// Power amplifier: V_amp = gain * V_in through a first-order low-pass, output clipped to
/// [v_out_min, v_out_max], current limited to [-i_sink_max, i_source_max] (ch. 7), or, with an
/// envelope, to the limits interpolated linearly in V_amp between its points (held constant
/// beyond the first and last point).
struct Amplifier {
  double gain = 20.0;            ///< [V/V] (AE Techron 7224 at max gain)
  double bandwidth_hz = 300e3;   ///< first-order bandwidth; 0 = ideal
  double v_out_min = -20.0;      ///< [V]
  double v_out_max = 150.0;      ///< [V]
  double i_source_max = 40.0;    ///< [A], > 0; 0 = unlimited
  double i_sink_max = 25.0;      ///< [A], magnitude of the sink limit; 0 = unlimited
  /// Output impedance (ch. 7.1: 5.3 mOhm + 0.95 uH for the PI E-481 / AE Techron 7224 class):
  /// r_out adds to R_damp in the drive loop; l_out > 0 makes the drive-loop current a state
  /// (L I' = V_amp - (R_damp + r_out) I - Vc). 0 = not modelled (the default).
  double r_out = 0.0;            ///< [Ohm]
  double l_out = 0.0;            ///< [H]
  std::vector<EnvelopePoint> envelope;  ///< V-I envelope, ascending v; replaces the two limits when set
  /// Current chopping (ch. 7.3.1, Fig. 7.4(b)), checked at every controller sample: when the
  /// sink current reaches chop_onset x i_sink_max (23 of 25 A) with a linearised slew |I| / (time
  /// since it turned negative) above chop_slew [A/s] (the text: ~0.09 A/us chops, 0.05 A/us does
  /// not), the sink limit drops to chop_fraction of |I| (-23 A -> -19 A) until the current turns
  /// positive again. chop_slew 0 = off (the default; the mechanism is not documented).
  double chop_slew = 0.0;
  double chop_onset = 23.0 / 25.0;
  double chop_fraction = 19.0 / 23.0;
  /// Limits [A] at the output voltage v: {+source, -sink}; +-inf where unlimited.
  std::pair<double, double> limits_at(double v) const;
  /// d(limit)/dV [A/V] at v for the source (first) and sink (second) limit.
  std::pair<double, double> limit_slopes_at(double v) const;
  bool operator==(const Amplifier&) const = default;
};

/// Displacement sensor: V = offset + gain * x_measured, first-order bandwidth, optional noise.
struct Sensor {
  bool enabled = true;
  double gain = 8000.0;          ///< [V/m] (8 mV/um); negative for an inverted probe
  double offset = 0.0;           ///< [V]
  double bandwidth_hz = 10e3;    ///< 0 = ideal
  double noise_rms = 0.0;        ///< [V] white noise added at each ADC sample
  std::uint64_t seed = 1;        ///< noise seed (runs are reproducible)
  bool operator==(const Sensor&) const = default;
};

/// Resistive divider in front of the ADC (Fig. 6.5: 1/3 with ~35 kHz low-pass).
struct Divider {
  bool enabled = true;
  double ratio = 1.0 / 3.0;
  double bandwidth_hz = 35e3;    ///< 0 = ideal
  bool operator==(const Divider&) const = default;
};

/// Uniform quantiser with clipping; bits = 0 means ideal (no quantisation, no clipping).
struct Converter {
  double v_min = 0.0;
  double v_max = 3.3;
  int bits = 12;
  /// Clip to [v_min, v_max] and round to the nearest of 2^bits levels.
  double convert(double v) const;
  bool operator==(const Converter&) const = default;
};

/// DAC: a Converter plus the range in which its output is linear (0.3-3.0 V on the F28379D).
/// Outputs outside the linear range are counted, not altered.
struct Dac {
  Converter conv{0.0, 3.3, 12};
  double linear_min = 0.0;
  double linear_max = 3.3;
  bool operator==(const Dac&) const = default;
};

/// Optional op-amp stage after the DAC (Fig. 6.3: 0.3..3 V -> -1..10 V): V = gain*V_dac + offset.
struct LevelShift {
  bool enabled = false;
  double gain = 1.0;
  double offset = 0.0;
  bool operator==(const LevelShift&) const = default;
};

/// Quadrant-shifting discharge branch (ch. 7.3.2, Fig. 7.8-7.9): a switch and a resistor across
/// the actuator's capacitance (after R_damp), closed `delay` after RELEASE and kept closed. Its
/// current Vc / resistance bypasses the amplifier, whose sink limit then no longer sets the
/// discharge speed (I_piezo = I_amp + I_R, Fig. 7.9).
struct DischargeBranch {
  double resistance = 1.0;  ///< [Ohm] R_1 of Fig. 7.9
  double delay = 15e-6;     ///< [s] from RELEASE to the switch conducting (t_delay, Fig. 7.9)
  bool operator==(const DischargeBranch&) const = default;
};

/// What drives the actuator (ch. 7.3.2, Fig. 7.10).
enum class DriverKind {
  amplifier,  ///< the linear amplifier (Amplifier) stays connected
  dc_supply,  ///< a slow DC supply (the Amplifier block with its low bandwidth) behind an isolation
              ///< switch that opens at RELEASE (I_driver = 0 from then on): only the branches discharge
};

/// Complete chain. The controller works in displacement units; `x_max` maps its output to the
/// DAC as V_DAC = u / x_max * v_span (ch. 5.2.2), and the ADC reading back to a position.
struct SignalChain {
  Amplifier amp;
  Sensor sensor;
  Divider divider;
  Converter adc{0.0, 3.3, 16};
  Dac dac;
  LevelShift shift;
  std::vector<DischargeBranch> branches;  ///< parallel quadrant-shifting branches (none by default)
  DriverKind driver = DriverKind::amplifier;
  double x_max = 0.0;   ///< [m]; set by the loader ("auto" = DC gain from u to x of 1)
  double v_span = 3.3;  ///< [V] (V_max - V_min) of the mapping; default DAC span

  /// Controller output (m) -> DAC command voltage.
  double dac_command(double u) const { return u / x_max * v_span; }
  /// DAC output -> amplifier input (level shift applied when enabled).
  double amp_input(double v_dac) const { return shift.enabled ? shift.gain * v_dac + shift.offset : v_dac; }
  /// Amplifier target voltage for a given amplifier input, clipped to its output range.
  double amp_target(double v_in) const;
  /// Position the controller computes from an ADC voltage, inverting the nominal chain
  /// (ch. 6.2.1: x = (V_base - V_ADC)/8000/K_divider for the inverted probe).
  double position_from_adc(double v_adc) const;
  /// Voltage that the sensor+divider produce at DC for a position (for ideal stages).
  double sensor_voltage(double x) const { return sensor.enabled ? sensor.offset + sensor.gain * x : x; }
  double divider_voltage(double v_sensor) const { return divider.enabled ? divider.ratio * v_sensor : v_sensor; }
  /// DC displacement produced by the full mapping span v_span for a given T/k [m/V]; x_max 'auto'
  /// takes this value, so the normalised loop (Table A.1) has a DC gain of 1.
  double span_displacement(double x_per_volt) const;
  bool operator==(const SignalChain&) const = default;
};

}  // namespace piezo::chain
