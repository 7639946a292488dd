#pragma once
/// @file input_file.hpp
/// Reads an input file (config, CSV table) whole, refusing what is not a regular file (FIFO,
/// device such as /dev/zero, directory) and what is larger than a limit, before reading it.

#include <cstdint>
#include <string>

namespace piezo::io {

/// Largest config file accepted (4 MiB).
inline constexpr std::uintmax_t kMaxConfigBytes = std::uintmax_t{4} << 20;
/// Largest CSV table (pwl reference or force) accepted (64 MiB).
inline constexpr std::uintmax_t kMaxTableBytes = std::uintmax_t{64} << 20;

/// Returns the bytes of the regular file `path`. Throws std::runtime_error("<path>: <reason>")
/// when it cannot be opened, is not a regular file, is larger than `max_bytes`, or its name
/// contains a NUL character.
std::string read_input_file(const std::string& path, std::uintmax_t max_bytes);

}  // namespace piezo::io
