// Checkpoint helpers: parameters, optimizer state and RNG streams into an io::Archive.
#pragma once

#include <string>

#include "lesson/rl/adam.h"
#include "lesson/rl/params.h"
#include "lesson/util/rng.h"

namespace lesson::io {
class Archive;
}

namespace lesson::rl {

void save_params(io::Archive& ar, const std::string& key, const ParamBuffer& p);
void load_params(const io::Archive& ar, const std::string& key, ParamBuffer& p);
void save_adam(io::Archive& ar, const std::string& key, FlatAdam& adam);
void load_adam(const io::Archive& ar, const std::string& key, FlatAdam& adam);
void save_rng(io::Archive& ar, const std::string& key, const Rng& rng);
void load_rng(const io::Archive& ar, const std::string& key, Rng& rng);

}  // namespace lesson::rl
