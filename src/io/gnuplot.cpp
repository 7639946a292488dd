#include "io/gnuplot.hpp"

#include <cstdio>
#include <cstdlib>
#include <stdexcept>

#include <fmt/format.h>

#include "io/atomic_file.hpp"

namespace piezo::io {

bool have_gnuplot() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

void require_gnuplot() {
  if (!have_gnuplot())
    throw std::runtime_error("plotting needs gnuplot (Debian: apt-get install gnuplot-nox); nothing was written");
}

void draw_png(const std::string& png, int width, int height, const std::string& body) {
  if (!have_gnuplot())
    throw std::runtime_error("plotting needs gnuplot (Debian: apt-get install gnuplot-nox); the other outputs were written");
  const std::string script = png + ".gp";
  write_atomically(script, [&](std::ostream& o) {
    o << fmt::format("set terminal pngcairo size {},{} noenhanced\n", width, height) << "set output '" << png
      << ".tmp'\n"
      << body;
  });
  const int rc = std::system(fmt::format("gnuplot '{}' 2>/dev/null && mv '{}.tmp' '{}'", script, png, png).c_str());
  std::remove(script.c_str());
  if (rc != 0) {
    std::remove((png + ".tmp").c_str());
    throw std::runtime_error(fmt::format("{}: gnuplot failed", png));
  }
}

}  // namespace piezo::io
