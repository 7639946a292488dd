#pragma once
// What the identification tests share: the shared captures' folder, the base scenario (the 415 g
// PPA40L preset with R = 1 Ohm, as the captures' truth) and the default free set.
#include <string>

#include "config/parameters.hpp"
#include "identify/identify.hpp"
#include "io/config_loader.hpp"

inline const std::string kShared = std::string(PIEZO_SOURCE_DIR) + "/../shared/data/scope/";
inline const std::string kDefault = std::string(PIEZO_SOURCE_DIR) + "/configs/default.json";

inline piezo::Config base_with_r1() {
  piezo::Config c = piezo::io::load_config(kDefault);
  piezo::config::set_text(c, "R", "1ohm");
  return c;
}

inline piezo::identify::Options fit_options() {
  piezo::identify::Options o;
  o.free = {"C", "T", "m", "k", "b"};
  return o;
}

/// The estimate named `name` among R C T m k b; throws if there is none.
inline const piezo::identify::ParameterEstimate& param(const piezo::identify::Result& r, const std::string& name) {
  for (const auto& p : r.params)
    if (p.name == name) return p;
  throw std::runtime_error("no parameter " + name);
}
