#include "lesson/rl/serialize.h"

#include <bit>
#include <cstdint>

#include "lesson/io/archive.h"

namespace lesson::rl {

void save_params(io::Archive& ar, const std::string& key, const ParamBuffer& p) {
  ar.put_floats(key, p.data(), p.numel());
}

void load_params(const io::Archive& ar, const std::string& key, ParamBuffer& p) {
  ar.get_floats(key, p.data(), p.numel());
  p.refresh_transposed();
}

void save_adam(io::Archive& ar, const std::string& key, FlatAdam& adam) {
  ar.put_floats(key + ".m", adam.exp_avg().data(), adam.exp_avg().size());
  ar.put_floats(key + ".v", adam.exp_avg_sq().data(), adam.exp_avg_sq().size());
  ar.put_scalar<int64_t>(key + ".steps", adam.steps());
  ar.put_scalar<double>(key + ".lr", adam.lr());
}

void load_adam(const io::Archive& ar, const std::string& key, FlatAdam& adam) {
  ar.get_floats(key + ".m", adam.exp_avg().data(), adam.exp_avg().size());
  ar.get_floats(key + ".v", adam.exp_avg_sq().data(), adam.exp_avg_sq().size());
  adam.set_steps(ar.scalar<int64_t>(key + ".steps"));
  adam.set_lr(ar.scalar<double>(key + ".lr"));
}

void save_rng(io::Archive& ar, const std::string& key, const Rng& rng) {
  const Rng::State s = rng.state();
  const uint64_t words[6] = {s.words[0], s.words[1], s.words[2], s.words[3],
                             s.has_spare_normal ? 1u : 0u, std::bit_cast<uint64_t>(s.spare_normal)};
  ar.put_u64s(key, words, 6);
}

void load_rng(const io::Archive& ar, const std::string& key, Rng& rng) {
  uint64_t w[6];
  ar.get_u64s(key, w, 6);
  rng.set_state({{w[0], w[1], w[2], w[3]}, w[4] != 0, std::bit_cast<double>(w[5])});
}

}  // namespace lesson::rl
