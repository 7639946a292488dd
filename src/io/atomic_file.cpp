#include "io/atomic_file.hpp"

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <unistd.h>

#include <fmt/format.h>

namespace piezo::io {

void write_atomically(const std::string& path, const std::function<void(std::ostream&)>& fill) {
  // A name no other call uses: the process id keeps processes apart, the counter calls within
  // one process (any thread), so two writers of the same target never share a temporary.
  static std::atomic<unsigned long long> counter{0};
  const std::string tmp = fmt::format("{}.tmp{}.{}", path, static_cast<long>(::getpid()),
                                      counter.fetch_add(1, std::memory_order_relaxed));
  try {
    {
      std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
      if (!f) throw std::runtime_error("cannot create file");
      fill(f);
      f.flush();
      if (!f) throw std::runtime_error("write failed");
    }
    std::filesystem::rename(tmp, path);
  } catch (const std::exception& e) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error(fmt::format("{}: {}", path, e.what()));
  }
}

}  // namespace piezo::io
