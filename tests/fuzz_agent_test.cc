// Fuzz tests of the inputs that reach LibTorch-linked code: presets resolved into a config (and
// the trainer that config builds), and checkpoints whose entries are damaged behind a valid CRC
// (a crafted file), loaded into a trainer that then trains on. See fuzz.h.
#include <unistd.h>

#include <filesystem>

#include "fuzz.h"
#include "lesson/exp/run.h"
#include "lesson/hrl/trainer.h"
#include "lesson/io/archive.h"
#include "lesson/util/options.h"

namespace lesson {
namespace {

namespace fs = std::filesystem;

fs::path fuzz_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / fmt::format("lesson_fuzz_{}_{}", ::getpid(), name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Every preset, mutated as text. A preset that resolves must also build its trainer; one that
// does not is refused with a ConfigError (naming the key), nothing else.
TEST(Fuzz, PresetResolver) {
  const fs::path dir = fuzz_dir("presets");
  std::vector<std::string> corpus;
  for (const auto& name : exp::preset_names())
    corpus.push_back(exp::preset_source(name).text);
  ASSERT_FALSE(corpus.empty());
  fuzz::Mutator m(corpus,
                  {"\n[low]\n", "\n[high]\n", "\n[phi]\n", "\n[run]\n", "\n[env]\n", "\n[eval]\n",
                   "\n[paper]\n", "=", " = 0\n", " = -1\n", " = 1e9\n", " = 2147483648\n",
                   " = nan\n", " = \"\"\n", " = [0]\n", ",0", ",-5", "hidden = 0,0\n",
                   "\nmax_episode_steps = 0\n", "\nbatch = 0\n", "\nc = 0\n", "\nk = 0\n",
                   "\nenv = \"nchain\"\n", "\nalgo = \"sac\"\n", "\"", "#"},
                  21);
  const fs::path preset = dir / "fuzz.toml";
  const auto t = fuzz::run(
      m, fuzz::iterations(400), dir / "findings",
      [&](const std::string& input) {
        fuzz::write_bytes(preset, input);
        exp::PresetRequest r;
        r.preset = preset.string();
        const hrl::TrainConfig config = exp::resolve_config(r);
        const hrl::Trainer trainer(config);
      },
      [](const std::exception& e) { return dynamic_cast<const ConfigError*>(&e) != nullptr; });
  fuzz::print("presets", t);
  EXPECT_GT(t.valid, 0);
  EXPECT_GT(t.refused, 0);
  if (!::testing::Test::HasFailure()) fs::remove_all(dir);
}

// A short run's checkpoint with one entry damaged (bytes, an interesting integer, its length,
// or the entry gone), the archive's own CRC valid. Loading it is refused cleanly, or it loads
// and the trainer trains an episode and evaluates without a crash; saving state that went
// non-finite is refused (rl::NonFiniteState), as the run loop would.
TEST(Fuzz, CheckpointEntries) {
  const fs::path dir = fuzz_dir("checkpoint");
  exp::PresetRequest r;
  r.preset = "point-maze";
  r.seed = 3;
  r.sets = {"low.actor_hidden=16,16", "low.critic_hidden=16,16", "high.hidden=16,16",
            "phi.hidden=8,8",         "low.updates_per_episode=5", "env.max_episode_steps=60",
            "high.random_episodes=1", "phi.start_episode=1",       "high.batch=8",
            "low.batch=8",            "eval.episodes=1"};
  const hrl::TrainConfig config = exp::resolve_config(r);
  io::Archive seed;
  {
    hrl::Trainer trainer(config);
    for (int i = 0; i < 4; ++i) trainer.train_episode();
    trainer.save(seed);
  }
  const std::vector<std::string> keys = seed.keys();
  Rng rng(22);
  int count = fuzz::iterations(300);
  fuzz::Tally tally;
  for (int i = 0; i < count && !::testing::Test::HasFailure(); ++i) {
    io::Archive ar;
    const std::string& victim = keys[rng.below(keys.size())];
    const int how = static_cast<int>(rng.below(4));
    for (const auto& key : keys) {
      const std::vector<char>& blob = seed.raw(key);
      if (key != victim) {
        ar.put_raw(key, blob.size()) = blob;
        continue;
      }
      if (how == 3) continue;  // the entry is gone
      std::vector<char> b = blob;
      if (how == 2) b.resize(rng.below(b.size() + 16));
      if (how == 1 && b.size() >= 8) {
        const uint64_t v = fuzz::Mutator::kInteresting[rng.below(std::size(fuzz::Mutator::kInteresting))];
        std::memcpy(b.data() + 8 * rng.below(b.size() / 8), &v, 8);
      }
      if (how == 0 && !b.empty())
        for (int k = 0; k < 4; ++k) b[rng.below(b.size())] ^= static_cast<char>(1u << rng.below(8));
      ar.put_raw(key, b.size()) = b;
    }
    const std::string what = fmt::format("input {}: entry '{}' damaged (way {})", i, victim, how);
    try {
      hrl::Trainer trainer(config);
      trainer.load(ar);
      trainer.train_episode();
      trainer.evaluate();
      io::Archive out;
      try {
        trainer.save(out);
      } catch (const rl::NonFiniteState&) {
      }
      ++tally.valid;
    } catch (const std::exception& e) {
      ++tally.refused;
      if (!fuzz::clean_error(e)) ADD_FAILURE() << what << ": " << typeid(e).name() << ": " << e.what();
    }
  }
  fuzz::print("checkpoint entries", tally);
  EXPECT_GT(tally.valid, 0);
  EXPECT_GT(tally.refused, 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace lesson
