#pragma once
/// @file measurement.hpp
/// One open-loop capture made ready for identification (ch. 3.2-3.4): which scope channel is the
/// drive, the displacement and the current; the falling edge; the fit window; each channel's
/// noise floor. The measured channels are converted to SI (metres, amperes) here, once.

#include <optional>
#include <string>
#include <vector>

#include "reference/drive.hpp"
#include "scope/capture.hpp"
#include "solvers/resolved.hpp"

namespace piezo::identify {

/// What each scope channel holds (piezo-fit --input, --displacement, --current, ...).
struct ChannelMap {
  std::string input = "CH2";  ///< the drive voltage
  reference::DriveAt input_at = reference::DriveAt::amplifier_output;  ///< where that probe sits
  std::string displacement = "CH3";   ///< sensor output [V]; empty: not measured
  double sensor_gain = 8e3;           ///< [V/m] of the displacement channel, > 0 (8 mV/um)
  bool invert = false;                ///< the sensor reads -gain x (wired the other way round)
  std::optional<double> offset = 0.0; ///< [V] sensor output at x = 0; nullopt: "auto" (fitted as a constant)
  std::string current = "CH4";        ///< current probe [A], positive into the actuator; empty: not measured
  std::optional<double> window_start; ///< [s]; default: pre_edge before the falling edge
  std::optional<double> window_end;   ///< [s]; default: the end of the capture
  double pre_edge = 100e-6;           ///< [s] the default window starts this long before the edge
  /// [s] width of the centred moving average applied to the drive before it is replayed;
  /// nullopt: automatic (the mean time between the drive's quantisation steps on the edge, when
  /// that spans at least two samples, else none); 0: none. Replaying a quantised staircase
  /// verbatim would drive a current spike of one step / R through R_damp at every step.
  std::optional<double> input_smoothing;
  /// A time base with gaps of more than scope::kMaxMissingSamples samples: false refuses it,
  /// true fits only the contiguous stretch that holds the falling edge (and says so in a warning).
  bool allow_gaps = false;
  /// Throws std::invalid_argument naming the offending field.
  void validate() const;
};

/// A measured channel inside the fit window, in SI.
struct MeasuredChannel {
  std::string name;            ///< as addressed (e.g. "CH3")
  std::string role;            ///< "displacement" or "current"
  std::string unit;            ///< "m" or "A"
  std::vector<double> values;  ///< one per window sample
  double sigma = 0;            ///< noise floor used as the weight (SI)
  double pre_edge_std = 0;     ///< standard deviation before the edge (SI)
  double lsb = 0;              ///< smallest step seen between consecutive samples (SI); 0 if none
  std::size_t pre_edge_samples = 0;
};

/// One capture ready for the fit.
struct Measurement {
  std::vector<std::string> files;    ///< the capture's source files
  std::string input;                 ///< channel name of the drive
  reference::Drive drive;            ///< the drive inside the window (linear interpolation)
  std::vector<double> t;             ///< [s] the window's sample times
  std::optional<MeasuredChannel> displacement;
  std::optional<MeasuredChannel> current;
  bool offset_auto = false;          ///< the displacement's offset is fitted as a constant
  double t_edge = 0;                 ///< [s] start of the falling edge of the drive
  double v_high = 0, v_low = 0;      ///< [V] drive level before the edge and its lowest value
  double input_lsb = 0;              ///< [V] smallest step of the drive between consecutive samples
  double input_smoothing = 0;        ///< [s] width of the moving average applied to the drive (0: none)
  /// The options "auto" can name, as given and used: the scope layout ("auto" or the layout
  /// asked for; the one read) and the drive's smoothing ("auto" or the width asked for; the
  /// width applied, "none" for 0).
  solvers::Resolved format, smoothing;
  double window_start = 0, window_end = 0;  ///< [s]
  std::vector<std::string> warnings;
};

/// Finds the edge, cuts the window, converts the channels and measures their noise floors.
///
/// Time base (scope/time_base.hpp): repeated or decreasing stamps are refused; a gap of more
/// than scope::kMaxMissingSamples samples is refused in one line naming its row and times, or,
/// with ChannelMap::allow_gaps, only the stretch that holds the edge is used; shorter gaps and a
/// jittery interval give warnings.
/// Falling edge (identify/edge.hpp): the drive's level before it (the median of the samples
/// before a sustained departure, its noise from the MAD of the differences) must drop by at
/// least 10 % of its largest magnitude; the edge starts at the last sample before the sustained
/// 50 % crossing that is still within max(3 noise sigma, 0.5 % of the drop) of that level.
/// Noise floor of each measured channel: sigma = max(std before the edge, lsb / sqrt(12)), the
/// second covering quantisation that is coarser than the noise (a flat quantised pre-edge record
/// says nothing about the error during the move, which is then uniform within one step).
/// Drive: a quantised edge (a staircase with steps of one LSB lasting several samples) is
/// replaced by its centred moving average over one step period, which restores a linear ramp
/// exactly (the rounded staircase equals the true value at the middle of each step) and leaves
/// the flat parts unchanged; ChannelMap::input_smoothing overrides the width.
/// Throws std::invalid_argument with one line naming the file and what is wrong (a missing
/// channel, no falling edge, a window outside the capture, too few samples).
Measurement prepare(const scope::Capture& capture, const ChannelMap& map);

}  // namespace piezo::identify
