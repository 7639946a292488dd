#include "io/input_file.hpp"

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fmt/format.h>

namespace piezo::io {

namespace {
std::string mib(std::uintmax_t bytes) { return fmt::format("{:.3g} MiB", static_cast<double>(bytes) / (1 << 20)); }

struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};
}  // namespace

std::string read_input_file(const std::string& path, std::uintmax_t max_bytes) {
  if (path.find('\0') != std::string::npos)
    throw std::runtime_error(fmt::format("{}: file name contains a NUL character", path.substr(0, path.find('\0'))));
  if (path.empty()) throw std::runtime_error("empty file name");
  // O_NONBLOCK: opening a FIFO must not wait for a writer; it is refused below anyway.
  Fd f{::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK)};
  if (f.fd < 0) throw std::runtime_error(fmt::format("{}: cannot open file ({})", path, std::strerror(errno)));
  struct stat st {};
  if (::fstat(f.fd, &st) != 0) throw std::runtime_error(fmt::format("{}: cannot open file ({})", path, std::strerror(errno)));
  if (S_ISDIR(st.st_mode)) throw std::runtime_error(fmt::format("{}: is a folder, expected a file", path));
  if (!S_ISREG(st.st_mode)) throw std::runtime_error(fmt::format("{}: not a regular file", path));
  const auto size = static_cast<std::uintmax_t>(st.st_size);
  if (size > max_bytes)
    throw std::runtime_error(fmt::format("{}: file is {} (at most {})", path, mib(size), mib(max_bytes)));
  std::string data;
  data.resize(static_cast<std::size_t>(size));
  std::size_t got = 0;
  char extra = 0;
  while (true) {  // read what fstat announced, plus one byte to detect a file that grows
    char* dst = got < data.size() ? data.data() + got : &extra;
    const std::size_t want = got < data.size() ? data.size() - got : 1;
    const ssize_t n = ::read(f.fd, dst, want);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(fmt::format("{}: read failed ({})", path, std::strerror(errno)));
    }
    if (n == 0) break;
    if (got >= data.size()) throw std::runtime_error(fmt::format("{}: file grew while it was read", path));
    got += static_cast<std::size_t>(n);
  }
  data.resize(got);
  return data;
}

}  // namespace piezo::io
