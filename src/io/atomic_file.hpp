#pragma once
/// @file atomic_file.hpp
/// Writes a file through a temporary in the same folder, fsyncs it and renames it into place,
/// so a reader never sees a half-written output. Temporaries are registered so that SIGINT and
/// SIGTERM remove them (install_cleanup_handlers()).

#include <functional>
#include <ostream>
#include <string>

namespace piezo::io {

/// Calls `fill` with a stream to a temporary file, fsyncs it, then renames it to `path`. On any
/// failure the temporary is removed and std::runtime_error("<path>: <reason>") is thrown. Safe
/// from several threads or processes at once, on different targets or the same one: every call
/// has its own temporary "<path>.tmp<pid>.<n>", and the rename is atomic, so the target holds one
/// complete version (the last renamed).
void write_atomically(const std::string& path, const std::function<void(std::ostream&)>& fill);

/// Flushes a file (or folder) to disk; throws std::runtime_error("<path>: ...") on failure.
void fsync_path(const std::string& path);

/// Remembers a temporary file (or, with `folder`, an empty folder this process created) to be
/// removed when SIGINT or SIGTERM arrives. At most 64 at a time; further ones are not tracked.
void register_temporary(const std::string& path, bool folder = false);
/// Forgets a temporary registered before (after it was renamed or removed).
void unregister_temporary(const std::string& path);
/// Installs SIGINT/SIGTERM handlers that remove the registered temporaries, then end the process
/// with the signal's default action. Idempotent.
void install_cleanup_handlers();

}  // namespace piezo::io
