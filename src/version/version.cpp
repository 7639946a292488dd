#include "version/version.hpp"

#include <Eigen/Core>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <sundials/sundials_config.h>

#include "piezo_build_info.hpp"

namespace piezo {

std::string_view version() { return PIEZO_VERSION; }
std::string_view git_revision() { return PIEZO_GIT_REVISION; }

std::string version_text(std::string_view tool) {
  return fmt::format(
      "{} (piezo-fms) {} (git {})\n"
      "SUNDIALS {}\nNLopt {}\nEigen {}.{}.{}\nfmt {}.{}.{}\nnlohmann-json {}.{}.{}",
      tool, version(), git_revision(), SUNDIALS_VERSION, PIEZO_NLOPT_VERSION, EIGEN_WORLD_VERSION,
      EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION, FMT_VERSION / 10000, FMT_VERSION / 100 % 100, FMT_VERSION % 100,
      NLOHMANN_JSON_VERSION_MAJOR, NLOHMANN_JSON_VERSION_MINOR, NLOHMANN_JSON_VERSION_PATCH);
}

}  // namespace piezo
