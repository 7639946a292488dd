#pragma once
/// @file file.hpp
/// The one bounded whole-file read: a regular file read whole, refused (before it is read) when
/// it is not a regular file (FIFO, device such as /dev/zero, folder) or larger than a limit.
/// Callers word the refusal: io::read_input_file for configs and tables, scope::read_file for
/// scope exports.

#include <cstdint>
#include <string>

namespace piezo::text {

/// Why a read was refused.
enum class ReadFailure { none, empty_name, nul_in_name, cannot_open, folder, not_regular, too_large, read_error, grew };

struct FileText {
  std::string data;                        ///< the bytes (when failure == none)
  ReadFailure failure = ReadFailure::none;
  std::uintmax_t size = 0;                 ///< the file's size (too_large: the size found)
  int error = 0;                           ///< errno of cannot_open / read_error
};

/// Reads the regular file `path` whole when it holds at most max_bytes; never throws for the
/// file itself (only std::bad_alloc).
FileText read_bounded(const std::string& path, std::uintmax_t max_bytes);

}  // namespace piezo::text
