#pragma once
/// @file random.hpp
/// The batch runs' names for the random-number module (rng/random.hpp): the generators and
/// seeds themselves live there once.

#include "rng/random.hpp"

namespace piezo::batch {

using rng::derive_seed;
using rng::parse_seed;
using rng::Rng;
using rng::splitmix64_mix;
using rng::SplitMix64;
using rng::Xoshiro256ss;

}  // namespace piezo::batch
