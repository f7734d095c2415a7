// Checkpoint helpers: parameters, optimizer state and RNG streams into an exp::Archive.
#pragma once

#include <string>

#include "lesson/rl/adam.h"
#include "lesson/rl/params.h"
#include "lesson/util/rng.h"

namespace lesson::exp {
class Archive;
}

namespace lesson::rl {

void save_params(exp::Archive& ar, const std::string& key, const ParamBuffer& p);
void load_params(const exp::Archive& ar, const std::string& key, ParamBuffer& p);
void save_adam(exp::Archive& ar, const std::string& key, FlatAdam& adam);
void load_adam(const exp::Archive& ar, const std::string& key, FlatAdam& adam);
void save_rng(exp::Archive& ar, const std::string& key, const Rng& rng);
void load_rng(const exp::Archive& ar, const std::string& key, Rng& rng);

}  // namespace lesson::rl
