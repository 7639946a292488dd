// The one bounded whole-file read (see file.hpp).
#include "text/file.hpp"

#include <cerrno>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace piezo::text {

namespace {
struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};
FileText refused(ReadFailure why, int error = 0, std::uintmax_t size = 0) {
  FileText f;
  f.failure = why;
  f.error = error;
  f.size = size;
  return f;
}
}  // namespace

FileText read_bounded(const std::string& path, std::uintmax_t max_bytes) {
  if (path.find('\0') != std::string::npos) return refused(ReadFailure::nul_in_name);
  if (path.empty()) return refused(ReadFailure::empty_name);
  // O_NONBLOCK: opening a FIFO must not wait for a writer; it is refused below anyway.
  Fd f{::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK)};
  if (f.fd < 0) return refused(ReadFailure::cannot_open, errno);
  struct stat st {};
  if (::fstat(f.fd, &st) != 0) return refused(ReadFailure::cannot_open, errno);
  if (S_ISDIR(st.st_mode)) return refused(ReadFailure::folder);
  if (!S_ISREG(st.st_mode)) return refused(ReadFailure::not_regular);
  const auto size = static_cast<std::uintmax_t>(st.st_size);
  if (size > max_bytes) return refused(ReadFailure::too_large, 0, size);
  FileText out;
  out.size = size;
  std::string& data = out.data;
  data.resize(static_cast<std::size_t>(size));
  std::size_t got = 0;
  char extra = 0;
  while (true) {  // read what fstat announced, plus one byte to detect a file that grows
    char* dst = got < data.size() ? data.data() + got : &extra;
    const std::size_t want = got < data.size() ? data.size() - got : 1;
    const ssize_t n = ::read(f.fd, dst, want);
    if (n < 0) {
      if (errno == EINTR) continue;
      return refused(ReadFailure::read_error, errno, size);
    }
    if (n == 0) break;
    if (got >= data.size()) return refused(ReadFailure::grew, 0, size);
    got += static_cast<std::size_t>(n);
  }
  data.resize(got);
  return out;
}

}  // namespace piezo::text
