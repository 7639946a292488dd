#include "io/atomic_file.hpp"

#include <array>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <stdexcept>

#include <fcntl.h>
#include <unistd.h>

#include <fmt/format.h>

namespace piezo::io {

namespace {

// Registry read by the signal handler: fixed slots, no allocation there. A slot is in use when
// its first byte is non-zero; kind 'f' = file (unlink), 'd' = folder (rmdir).
constexpr std::size_t kSlots = 64, kPathMax = 4096;
struct Slot {
  std::atomic<char> kind{0};
  char path[kPathMax];
};
std::array<Slot, kSlots> g_slots;
std::mutex g_mutex;

extern "C" void cleanup_and_reraise(int sig) {
  for (auto& s : g_slots)
    if (s.kind.load() == 'f') ::unlink(s.path);
  for (std::size_t i = kSlots; i-- > 0;)  // folders after files, newest first
    if (g_slots[i].kind.load() == 'd') ::rmdir(g_slots[i].path);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

}  // namespace

void register_temporary(const std::string& path, bool folder) {
  if (path.size() + 1 > kPathMax) return;
  std::lock_guard<std::mutex> lock(g_mutex);
  for (auto& s : g_slots)
    if (s.kind.load() == 0) {
      std::memcpy(s.path, path.c_str(), path.size() + 1);
      s.kind.store(folder ? 'd' : 'f');
      return;
    }
}

void unregister_temporary(const std::string& path) {
  std::lock_guard<std::mutex> lock(g_mutex);
  for (auto& s : g_slots)
    if (s.kind.load() != 0 && path == s.path) {
      s.kind.store(0);
      return;
    }
}

void install_cleanup_handlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    struct sigaction sa {};
    sa.sa_handler = cleanup_and_reraise;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
  });
}

void fsync_path(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error(fmt::format("{}: cannot open for fsync ({})", path, std::strerror(errno)));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0 && err != EINVAL) throw std::runtime_error(fmt::format("{}: fsync failed ({})", path, std::strerror(err)));
}

void write_atomically(const std::string& path, const std::function<void(std::ostream&)>& fill) {
  // A name no other call uses: the process id keeps processes apart, the counter calls within
  // one process (any thread), so two writers of the same target never share a temporary.
  static std::atomic<unsigned long long> counter{0};
  const std::string tmp = fmt::format("{}.tmp{}.{}", path, static_cast<long>(::getpid()),
                                      counter.fetch_add(1, std::memory_order_relaxed));
  register_temporary(tmp);
  try {
    {
      std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
      if (!f) throw std::runtime_error("cannot create file");
      fill(f);
      f.flush();
      if (!f) throw std::runtime_error("write failed");
    }
    fsync_path(tmp);
    std::filesystem::rename(tmp, path);
    unregister_temporary(tmp);
  } catch (const std::exception& e) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    unregister_temporary(tmp);
    throw std::runtime_error(fmt::format("{}: {}", path, e.what()));
  }
}

}  // namespace piezo::io
