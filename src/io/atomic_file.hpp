#pragma once
/// @file atomic_file.hpp
/// Writes a file through a temporary in the same folder and renames it into place, so a reader
/// never sees a half-written output.

#include <functional>
#include <ostream>
#include <string>

namespace piezo::io {

/// Calls `fill` with a stream to a temporary file, then renames it to `path`. On any failure the
/// temporary is removed and std::runtime_error("<path>: <reason>") is thrown. Safe from several
/// threads or processes at once, on different targets or the same one: every call has its own
/// temporary "<path>.tmp<pid>.<n>", and the rename is atomic, so the target holds one complete
/// version (the last renamed).
void write_atomically(const std::string& path, const std::function<void(std::ostream&)>& fill);

}  // namespace piezo::io
