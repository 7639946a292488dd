#pragma once
/// @file capture.hpp
/// One oscilloscope capture as plain data: a shared time vector, the channels (as the scope names
/// them and as CH1..CHn), and the metadata the export carried. Readers are in readers.hpp; the
/// accepted layouts and the channel-naming rules are described in docs/scope-formats.md.

#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace piezo::scope {

/// Export layouts the readers understand. `automatic` asks the reader to detect the layout.
enum class Format { automatic, plain, tek, tds, keysight, rigol, lecroy, siglent, semicolon };

/// Short name of a layout ("plain", "tek", "tds", "keysight", "rigol", "lecroy", "siglent",
/// "semicolon", "auto"), as accepted by parse_format() and printed in messages.
std::string_view format_name(Format f);

/// Parses a layout name (case-insensitive; "auto" gives Format::automatic). Throws
/// std::invalid_argument listing the accepted names.
Format parse_format(std::string_view name);

/// A file-content error: the message is one line "<file>: row <n>: <what was expected>"
/// (or "<file>: <problem>" when no row applies). `row` is the 1-based line number, 0 if none.
class ReadError : public std::runtime_error {
 public:
  ReadError(std::string file, std::size_t row, const std::string& what);
  const std::string& file() const noexcept { return file_; }
  std::size_t row() const noexcept { return row_; }

 private:
  std::string file_;
  std::size_t row_;
};

/// One recorded channel.
struct Channel {
  std::string name;            ///< as the scope spells it: "2", "CH2", "C2", "v_piezo", ...
  std::string alias;           ///< canonical "CHn", empty when the name carries no channel number
  std::string unit;            ///< SI unit of `values` ("V", "A", ...), empty if the file does not say
  std::string file;            ///< file the channel was read from
  std::vector<double> values;  ///< one value per time sample, SI
};

/// One capture: every channel is sampled at `time`.
struct Capture {
  std::vector<std::string> files;     ///< source files, in the order given
  Format format = Format::automatic;  ///< layout of the (first) source file
  bool format_detected = false;       ///< the layout was detected (asked for as "auto"), not given
  std::string model;                  ///< scope model if the export states it, else empty
  std::vector<double> time;           ///< [s], strictly increasing
  std::vector<Channel> channels;
  /// [s]: as the metadata states it when the time column agrees to 0.1 %, else (t_last - t_0)/(n - 1)
  double sample_interval = 0.0;
  std::size_t record_length = 0;  ///< number of samples read (== time.size())
  /// 1-based line of the first sample in the (first) file, so that sample i is on line first_row + i;
  /// 0 when the capture was not read from a file
  std::size_t first_row = 0;
  /// Metadata rows as key and the rest of the row (cells joined by ','), in file order.
  std::vector<std::pair<std::string, std::string>> metadata;

  /// Channel by the scope's name (exact, then case-insensitive) or by its canonical CHn alias in
  /// any vendor spelling ("2", "C2", "ch2", "CH2 [V]", "CH2(V)"); nullptr if there is none.
  const Channel* find(std::string_view name) const noexcept;
  /// As find(), but throws std::invalid_argument naming the file(s) and listing the channels.
  const Channel& channel(std::string_view name) const;
  /// "name = CHn" for every channel, comma separated (what error messages list).
  std::string channel_list() const;
};

/// Channel number in a vendor spelling of a channel name: "2", "C2", "CH2", "ch 2", "Channel 2",
/// "CHAN2", "CH2 [V]", "CH2(V)", "C2--Trace", "CH3:V" give 2 or 3; anything else ("MATH1", "F1",
/// "v_piezo", "Ampl") gives 0.
int channel_number(std::string_view name) noexcept;

/// What a file name says about the channel the file holds.
struct FileNameChannel {
  int number = 0;          ///< the channel, 0 when the name names none or is ambiguous
  bool ambiguous = false;  ///< the name holds tokens of two different channels ("CH2_CH3.csv")
  std::string tokens;      ///< the channel tokens found, quoted and comma separated, for messages
};

/// Channel stated in a file name, the directory part and the extension ignored: a whole
/// alphanumeric token anywhere in the name, in any case: "CH2", "ch2", "Chan2", "Channel2", "C2"
/// ("run3_C2--Trace--00000.csv"), "C2Trace00000" (LeCroy), "F0000CH2" (Tektronix TDS),
/// ("bench-2026-05-04.CH3.CSV"); and a bare "_2" ending the name ("capture_2.csv", 1..8) only
/// when no other token names a channel. Two tokens naming different channels are ambiguous.
FileNameChannel channel_in_file_name(std::string_view path);

/// channel_in_file_name(path).number: 0 when the name names no channel or two.
int channel_number_in_file_name(std::string_view path) noexcept;

}  // namespace piezo::scope
