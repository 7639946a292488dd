#include "io/input_file.hpp"

#include <cstring>
#include <stdexcept>

#include <fmt/format.h>

#include "text/file.hpp"

namespace piezo::io {

namespace {
std::string mib(std::uintmax_t bytes) { return fmt::format("{:.3g} MiB", static_cast<double>(bytes) / (1 << 20)); }
}  // namespace

std::string read_input_file(const std::string& path, std::uintmax_t max_bytes) {
  text::FileText f = text::read_bounded(path, max_bytes);
  using F = text::ReadFailure;
  switch (f.failure) {
    case F::none: return std::move(f.data);
    case F::nul_in_name:
      throw std::runtime_error(fmt::format("{}: file name contains a NUL character", path.substr(0, path.find('\0'))));
    case F::empty_name: throw std::runtime_error("empty file name");
    case F::cannot_open: throw std::runtime_error(fmt::format("{}: cannot open file ({})", path, std::strerror(f.error)));
    case F::folder: throw std::runtime_error(fmt::format("{}: is a folder, expected a file", path));
    case F::not_regular: throw std::runtime_error(fmt::format("{}: not a regular file", path));
    case F::too_large: throw std::runtime_error(fmt::format("{}: file is {} (at most {})", path, mib(f.size), mib(max_bytes)));
    case F::read_error: throw std::runtime_error(fmt::format("{}: read failed ({})", path, std::strerror(f.error)));
    case F::grew: throw std::runtime_error(fmt::format("{}: file grew while it was read", path));
  }
  throw std::runtime_error(fmt::format("{}: cannot read", path));
}

}  // namespace piezo::io
