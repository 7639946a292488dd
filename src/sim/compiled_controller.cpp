#include "sim/compiled_controller.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <dlfcn.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>

extern char** environ;

namespace piezo::sim {

namespace fs = std::filesystem;

namespace {

// Mirrors piezo_isr_info of the generated header (docs/isr.md).
struct IsrInfo {
  int abi;
  int q31;
  int adc_bits;
  int dac_bits;
  unsigned long state_bytes;
  float x_full_scale_m;
};
constexpr int kAbi = 1;
constexpr std::uintmax_t kMaxSourceBytes = 16u << 20;

std::string fail(const std::string& dir, const std::string& what) {
  return fmt::format("C controller {}: {}", dir, what);
}

struct Fnv {
  std::uint64_t h = 1469598103934665603ull;
  void add(const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  }
  void add(const std::string& s) {
    const std::uint64_t n = s.size();
    add(&n, sizeof n);
    add(s.data(), s.size());
  }
};

std::string find_program(const std::string& name) {
  if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0 ? name : std::string();
  const char* path = std::getenv("PATH");
  std::stringstream ss(path ? path : "/usr/bin:/bin");
  std::string d;
  while (std::getline(ss, d, ':')) {
    const std::string p = (fs::path(d.empty() ? "." : d) / name).string();
    struct stat st{};
    if (::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(p.c_str(), X_OK) == 0) return p;
  }
  return {};
}

struct RunResult {
  bool timed_out = false;
  int status = 0;  // exit status, or 128 + signal
  std::string output;
};

// Runs argv (no shell) in its own process group with stdin from /dev/null and stdout + stderr
// into `log`; kills the group after `limit_s`.
RunResult run_program(const std::vector<std::string>& argv, const std::string& log, double limit_s) {
  posix_spawn_file_actions_t fa;
  posix_spawnattr_t at;
  posix_spawn_file_actions_init(&fa);
  posix_spawnattr_init(&at);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  posix_spawnattr_setflags(&at, POSIX_SPAWN_SETPGROUP);
  posix_spawnattr_setpgroup(&at, 0);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = ::posix_spawn(&pid, argv[0].c_str(), &fa, &at, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  posix_spawnattr_destroy(&at);
  if (rc != 0) throw std::runtime_error(fmt::format("cannot run {} ({})", argv[0], std::strerror(rc)));
  RunResult r;
  const auto t0 = std::chrono::steady_clock::now();
  int st = 0;
  for (;;) {
    const pid_t w = ::waitpid(pid, &st, WNOHANG);
    if (w == pid) break;
    if (w < 0 && errno != EINTR) break;
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > limit_s) {
      ::kill(-pid, SIGKILL);
      ::waitpid(pid, &st, 0);
      r.timed_out = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  std::ifstream in(log, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), {});
  if (text.size() > 65536) text.resize(65536);
  r.output = std::move(text);
  return r;
}

// The first `n` non-empty lines, joined with " | ", control bytes replaced.
std::string first_lines(const std::string& text, int n) {
  std::stringstream ss(text);
  std::string line, out;
  int k = 0;
  while (k < n && std::getline(ss, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    for (auto& ch : line)
      if (static_cast<unsigned char>(ch) < 0x20) ch = ' ';
    out += (k++ ? " | " : "") + line;
  }
  return out.empty() ? "(no message)" : out;
}

std::string default_cache_dir() {
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x == '/') return (fs::path(x) / "piezo-fms" / "cc").string();
  if (const char* h = std::getenv("HOME"); h && *h == '/') return (fs::path(h) / ".cache" / "piezo-fms" / "cc").string();
  throw std::runtime_error("no cache folder: set XDG_CACHE_HOME or HOME");
}

// Creates the cache folder (mode 0700) and checks that it is ours and not writable by others.
void prepare_cache(const std::string& dir) {
  std::error_code ec;
  fs::path p(dir);
  std::vector<fs::path> missing;
  for (fs::path q = p; !q.empty() && !fs::exists(fs::symlink_status(q, ec)); q = q.parent_path()) {
    missing.push_back(q);
    if (q == q.parent_path()) break;
  }
  for (auto it = missing.rbegin(); it != missing.rend(); ++it)
    if (::mkdir(it->c_str(), 0700) != 0 && errno != EEXIST)
      throw std::runtime_error(fmt::format("cache folder {}: cannot create it ({})", it->string(), std::strerror(errno)));
  struct stat st{};
  if (::lstat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    throw std::runtime_error(fmt::format("cache folder {}: not a folder", dir));
  if (st.st_uid != ::getuid())
    throw std::runtime_error(fmt::format("cache folder {}: owned by another user", dir));
  if (st.st_mode & (S_IWGRP | S_IWOTH))
    throw std::runtime_error(fmt::format("cache folder {}: writable by others (chmod go-w it)", dir));
}

}  // namespace

const std::vector<std::string>& c_flags() {
  static const std::vector<std::string> f{"-std=c99", "-O2", "-fPIC", "-shared"};
  return f;
}

CompiledController::CompiledController(const std::string& dir, const chain::SignalChain& chain,
                                       const CompileOptions& opt)
    : chain_(chain) {
  info_.dir = dir;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw std::runtime_error(fail(dir, "not a folder"));
  // The sources: every *.c (compiled) and *.h (hashed) of the folder, in name order.
  std::vector<fs::path> c_files, h_files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file(ec)) continue;
    const auto ext = e.path().extension().string();
    if (ext == ".c") c_files.push_back(e.path());
    else if (ext == ".h") h_files.push_back(e.path());
  }
  if (ec) throw std::runtime_error(fail(dir, "cannot list the folder (" + ec.message() + ")"));
  if (c_files.empty()) throw std::runtime_error(fail(dir, "no .c file in the folder (write one with piezo-sim export-c)"));
  std::sort(c_files.begin(), c_files.end());
  std::sort(h_files.begin(), h_files.end());

  std::string cc = opt.compiler;
  if (cc.empty()) {
    const char* env = std::getenv("CC");
    cc = env && *env ? env : "cc";
  }
  const std::string prog = find_program(cc);
  if (prog.empty())
    throw std::runtime_error(fail(dir, fmt::format("no C compiler: '{}' not found ({})", cc,
                                                   std::getenv("CC") ? "CC names it" : "install cc or set CC")));
  info_.compiler = prog;
  const std::string cache = opt.cache_dir.empty() ? default_cache_dir() : opt.cache_dir;
  try {
    prepare_cache(cache);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(fail(dir, e.what()));
  }
  const std::string tag = fmt::format("{}-{}", static_cast<long>(::getpid()),
                                      std::chrono::steady_clock::now().time_since_epoch().count());
  const std::string log = (fs::path(cache) / (".log-" + tag)).string();
  struct LogGuard {
    std::string p;
    ~LogGuard() { ::unlink(p.c_str()); }
  } guard{log};
  {
    RunResult v;
    try {
      v = run_program({prog, "--version"}, log, std::min(opt.time_limit_s, 20.0));
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(fail(dir, e.what()));
    }
    if (v.timed_out || v.status != 0)
      throw std::runtime_error(fail(dir, fmt::format("{} --version failed: {}", prog, first_lines(v.output, 1))));
    info_.compiler_version = first_lines(v.output, 1);
  }
  Fnv h;
  h.add("piezo-fms cc cache 1");
  h.add(prog);
  h.add(info_.compiler_version);
  for (const auto& f : c_flags()) h.add(f);
  std::uintmax_t total = 0;
  for (const auto* list : {&c_files, &h_files})
    for (const auto& f : *list) {
      total += fs::file_size(f, ec);
      if (total > kMaxSourceBytes) throw std::runtime_error(fail(dir, "the sources exceed 16 MiB"));
      std::ifstream in(f, std::ios::binary);
      if (!in) throw std::runtime_error(fail(dir, f.filename().string() + ": cannot read"));
      const std::string text((std::istreambuf_iterator<char>(in)), {});
      h.add(f.filename().string());
      h.add(text);
    }
  info_.source_hash = fmt::format("{:016x}", h.h);
  info_.library = (fs::path(cache) / (info_.source_hash + ".so")).string();

  struct stat st{};
  info_.cache_hit = ::lstat(info_.library.c_str(), &st) == 0 && S_ISREG(st.st_mode) && st.st_uid == ::getuid();
  if (!info_.cache_hit) {
    const std::string tmp = (fs::path(cache) / (".so-" + tag)).string();
    std::vector<std::string> argv{prog};
    for (const auto& f : c_flags()) argv.push_back(f);
    argv.push_back("-o");
    argv.push_back(tmp);
    for (const auto& f : c_files) argv.push_back(fs::absolute(f).string());
    RunResult r;
    try {
      r = run_program(argv, log, opt.time_limit_s);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(fail(dir, e.what()));
    }
    if (r.timed_out || r.status != 0) {
      ::unlink(tmp.c_str());
      if (r.timed_out)
        throw std::runtime_error(fail(dir, fmt::format("the C compiler did not finish within {:g} s", opt.time_limit_s)));
      throw std::runtime_error(fail(dir, fmt::format("compile error: {}", first_lines(r.output, 3))));
    }
    if (::rename(tmp.c_str(), info_.library.c_str()) != 0) {
      const int e = errno;
      ::unlink(tmp.c_str());
      throw std::runtime_error(fail(dir, fmt::format("cannot put {} in place ({})", info_.library, std::strerror(e))));
    }
  }
  handle_ = ::dlopen(info_.library.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle_) {
    const char* e = ::dlerror();
    throw std::runtime_error(fail(dir, fmt::format("cannot load the compiled code: {}", first_lines(e ? e : "", 1))));
  }
  auto sym = [&](const char* name) {
    void* p = ::dlsym(handle_, name);
    if (!p) {
      ::dlclose(handle_);
      handle_ = nullptr;
      throw std::runtime_error(
          fail(dir, fmt::format("missing symbol {} (the folder needs piezo_isr.c from piezo-sim export-c)", name)));
    }
    return p;
  };
  auto* describe = reinterpret_cast<const IsrInfo* (*)()>(sym("piezo_isr_describe"));
  init_ = reinterpret_cast<void (*)(void*)>(sym("piezo_isr_init"));
  step_ = sym("piezo_isr_step");
  const IsrInfo* in = describe();
  auto refuse = [&](const std::string& why) {
    ::dlclose(handle_);
    handle_ = nullptr;
    throw std::runtime_error(fail(dir, why));
  };
  if (!in || in->abi != kAbi) refuse(fmt::format("piezo_isr_describe(): expected ABI {}", kAbi));
  if (in->state_bytes == 0 || in->state_bytes > (1u << 20)) refuse("piezo_isr_describe(): state_bytes not in 1..1 MiB");
  const int adc_bits = std::max(0, chain.adc.bits), dac_bits = std::max(0, chain.dac.conv.bits);
  if (in->adc_bits != adc_bits)
    refuse(fmt::format("the code was generated for a {}-bit ADC, the scenario's chain.adc.bits is {}", in->adc_bits, adc_bits));
  if (in->dac_bits != dac_bits)
    refuse(fmt::format("the code was generated for a {}-bit DAC, the scenario's chain.dac.bits is {}", in->dac_bits, dac_bits));
  info_.q31 = in->q31 != 0;
  info_.adc_bits = adc_bits;
  info_.dac_bits = dac_bits;
  info_.x_full_scale_m = in->x_full_scale_m;
  if (info_.q31) {
    if (adc_bits == 0 || dac_bits == 0) refuse("Q31 code needs quantised converters");
    if (!(in->x_full_scale_m > 0.0f)) refuse("piezo_isr_describe(): Q31 code without x_full_scale_m");
    abi_ = Abi::q_i_i;
    q_per_m_ = std::ldexp(1.0, 31) / in->x_full_scale_m;
  } else {
    abi_ = adc_bits ? (dac_bits ? Abi::f_i_i : Abi::f_i_f) : (dac_bits ? Abi::f_f_i : Abi::f_f_f);
  }
  adc_lsb_ = adc_bits ? (chain.adc.v_max - chain.adc.v_min) / (std::ldexp(1.0, adc_bits) - 1.0) : 1.0;
  dac_lsb_ = dac_bits ? (chain.dac.conv.v_max - chain.dac.conv.v_min) / (std::ldexp(1.0, dac_bits) - 1.0) : 1.0;
  state_.assign((in->state_bytes + sizeof(std::max_align_t) - 1) / sizeof(std::max_align_t), std::max_align_t{});
  reset();
}

CompiledController::~CompiledController() {
  if (handle_) ::dlclose(handle_);
}

void CompiledController::reset() {
  std::fill(state_.begin(), state_.end(), std::max_align_t{});
  init_(state_.data());
  u_ = 0.0;
}

double CompiledController::call(double x_ref, double adc) {
  void* st = state_.data();
  switch (abi_) {
    case Abi::f_i_i:
      return reinterpret_cast<std::int32_t (*)(void*, float, std::int32_t)>(step_)(st, static_cast<float>(x_ref),
                                                                                 static_cast<std::int32_t>(adc));
    case Abi::f_f_i:
      return reinterpret_cast<std::int32_t (*)(void*, float, float)>(step_)(st, static_cast<float>(x_ref),
                                                                          static_cast<float>(adc));
    case Abi::f_i_f:
      return reinterpret_cast<float (*)(void*, float, std::int32_t)>(step_)(st, static_cast<float>(x_ref),
                                                                          static_cast<std::int32_t>(adc));
    case Abi::f_f_f:
      return reinterpret_cast<float (*)(void*, float, float)>(step_)(st, static_cast<float>(x_ref),
                                                                   static_cast<float>(adc));
    case Abi::q_i_i: {
      const double q = std::clamp(std::round(x_ref * q_per_m_), -2147483648.0, 2147483647.0);
      return reinterpret_cast<std::int32_t (*)(void*, std::int32_t, std::int32_t)>(step_)(
          st, static_cast<std::int32_t>(q), static_cast<std::int32_t>(adc));
    }
  }
  return 0.0;
}

double CompiledController::step(double x_ref, double v_adc) {
  const auto& adc = chain_.adc;
  const double count = adc.bits > 0 ? std::round((v_adc - adc.v_min) / adc_lsb_) : v_adc;
  const double out = call(x_ref, count);
  const auto& dac = chain_.dac.conv;
  const double cmd = dac.bits > 0 ? dac.v_min + out * dac_lsb_ : out;
  u_ = cmd / chain_.v_span * chain_.x_max;
  return cmd;
}

}  // namespace piezo::sim
