#include "lesson/hrl/config.h"

#include <fmt/format.h>


namespace lesson::hrl {
void bind_sac(OptionBinder& b, rl::SacConfig& sac, const std::string& who) {
  constexpr double kBig = 1e12;
  b.add("hidden", &sac.hidden, who + "hidden widths of the policy and both Q networks", 1, 1 << 16);
  b.add("lr", &sac.lr, who + "Adam learning rate (policy and critic)", 0.0, 1.0);
  b.add("gamma", &sac.gamma, who + "discount", 0.0, 1.0);
  b.add("tau", &sac.tau, who + "target smoothing per update", 0.0, 1.0);
  b.add("alpha", &sac.alpha, who + "fixed entropy coefficient", 0.0, kBig);
  b.add("separate_critic_steps", &sac.separate_critic_steps,
        who + "L1 and L2 each take a step of the one critic Adam, so each Q network also gets a "
              "zero-gradient momentum step per update, as the reference ran on PyTorch 1.4 "
              "(Quirk A4); false: one joint step on L1 + L2");
}

void TrainConfig::bind(OptionBinder& b, const std::vector<std::string>& methods,
                       std::span<const SectionType> sections_of) {
  constexpr double kBig = 1e12;
  b.set_prefix("run.");
  b.add("env", &run.env, "environment name", envs::env_names());
  b.add("seed", &run.seed, "seed of every random stream of the run");
  b.add("total_steps", &run.total_steps, "env steps to train for", 1, 10'000'000'000L);
  b.add("threads", &run.threads, "math threads (1 unless a benchmark shows a gain)", 1, 64);
  b.add("onednn", &run.onednn, "run the networks' GEMMs on oneDNN (false: LibTorch's addmm)");
  b.add("raw_passes", &run.raw_passes,
        "hand-written forward/backward passes on oneDNN, no autograd (false: LibTorch autograd; "
        "same mathematics within float rounding)");
  b.add("learner_threads", &run.learner_threads,
        "2: the critic step beside the actor step, the env step beside the per-step updates, on a "
        "second thread (same results bit for bit; only where the process has two CPUs); 1: all "
        "on one thread; 0: auto, 2 unless the process has one CPU or another process keeps a core busy",
        0, 2);

  b.set_prefix("env.");
  env.bind(b);

  b.set_prefix("high.");
  b.add("c", &high.c, "high-level decision interval (env steps)", 1, 100000);
  b.add("abs_range", &high.abs_range, "bound of the high-level delta in phi space", 1e-6, kBig);
  b.add("random_episodes", &high.random_episodes,
        "episodes of uniformly random deltas before the policy acts", 0, 1 << 30);
  b.add("subgoal_clip", &high.subgoal_clip, "absolute subgoal clip", 0.0, kBig);
  b.add("batch", &high.batch, "SAC batch size", 1, 1 << 20);
  b.add("buffer_size", &high.buffer_size, "high-level replay capacity (transitions)", 1, 1 << 30);
  b.add("clamp_target", &high.clamp_target, "clamp SAC targets to [-T, 0] (Quirk A8)");
  bind_sac(b, high.sac, "");

  b.set_prefix("low.");
  b.add("algo", &low.algo, "ddpg (reference) or sac (paper Appendix B)", {"ddpg", "sac"});
  b.add("actor_hidden", &low.ddpg.actor_hidden, "ddpg actor hidden widths", 1, 1 << 16);
  b.add("critic_hidden", &low.ddpg.critic_hidden, "ddpg critic hidden widths", 1, 1 << 16);
  b.add("lr_actor", &low.ddpg.lr_actor, "ddpg actor learning rate", 0.0, 1.0);
  b.add("lr_critic", &low.ddpg.lr_critic, "ddpg critic learning rate", 0.0, 1.0);
  b.add("critic_weight_decay", &low.ddpg.critic_weight_decay, "ddpg critic L2 (coupled)", 0.0, 1.0);
  b.add("polyak", &low.ddpg.polyak, "ddpg target = polyak * target + (1 - polyak) * online", 0.0, 1.0);
  b.add("grad_clip", &low.ddpg.grad_clip, "ddpg gradient-norm clip", 0.0, kBig);
  b.add("action_l2", &low.ddpg.action_l2, "ddpg action penalty", 0.0, kBig);
  b.add("distance_transform", &low.ddpg.distance_transform,
        "ddpg critic output read as a distance: Q = -(1 - gamma^d)/(1 - gamma) (Quirk A15)");
  b.add("gamma", &low.ddpg.gamma, "discount (ddpg)", 0.0, 1.0);
  b.add("sac_hidden", &low.sac.hidden, "sac hidden widths", 1, 1 << 16);
  b.add("sac_lr", &low.sac.lr, "sac learning rate", 0.0, 1.0);
  b.add("sac_tau", &low.sac.tau, "sac target smoothing", 0.0, 1.0);
  b.add("sac_alpha", &low.sac.alpha, "sac entropy coefficient", 0.0, kBig);
  b.add("sac_gamma", &low.sac.gamma, "discount (sac)", 0.0, 1.0);
  b.add("sac_unit_actions", &low.sac_unit_actions,
        "sac acts in [-1, 1]^n, scaled to the action bound at the env; false: the policy's scale is "
        "the bound itself (the Ant's +-16 reaches the critic)");
  b.add("updates_per_episode", &low.updates_per_episode, "updates after each episode", 0, 1 << 20);
  b.add("update_every_step", &low.update_every_step,
        "one update per env step during collection instead of the episode-end burst");
  b.add("batch", &low.batch, "batch size", 1, 1 << 20);
  b.add("reward_coeff", &low.reward_coeff, "low reward = -coeff * ||phi(s') - g||", 0.0, kBig);
  b.add("done_distance", &low.done_distance, "terminal when ||phi(s') - g|| <= this", 0.0, kBig);
  b.add("fresh_phi", &low.fresh_phi,
        "recompute phi(s') and the subgoal with the current phi at sample time (Quirk A1 option; "
        "the reference uses the stored values)");
  b.add("noise_eps", &low.noise_eps, "Gaussian exploration std, in units of a_max", 0.0, kBig);
  b.add("random_eps", &low.random_eps, "probability of a uniform random action", 0.0, 1.0);
  b.add("lr_decay_every", &low.lr_decay_every, "halve the learning rate every n episodes (0: never)",
        0, 1 << 30);
  b.add("target_update_period", &low.target_update_period, "soft update after every n-th update",
        1, 1 << 20);
  b.add("buffer_episodes", &low.buffer_episodes, "replay capacity in episodes (0: 1e6 / T)", 0,
        1 << 30);

  b.set_prefix("phi.");
  b.add("method", &phi.method, "the method: a subgoal space or a baseline (exp/methods.cc)", methods);
  b.add("hidden", &phi.slowness.hidden, "phi hidden widths", 1, 1 << 16);
  b.add("dim", &phi.slowness.dim, "subgoal dimension k", 1, 64);
  b.add("lr", &phi.slowness.lr, "phi Adam learning rate", 0.0, 1.0);
  b.add("batch", &phi.slowness.batch, "triplets per update", 1, 1 << 20);
  b.add("loss", &phi.slowness.loss, "reference (mean squared) or paper (Eq. 2 norms)",
        {"reference", "paper"});
  b.add("margin", &phi.slowness.margin, "margin m", 0.0, kBig);
  b.add("start_episode", &phi.start_episode, "phi updates once episode > this", 0, 1 << 30);
  b.add("freeze_at_step", &phi.freeze_at_step, "stop phi updates at this env step (0: never)", 0,
        10'000'000'000L);

  for (const SectionType& t : sections_of) this->sections.get(t.prefix, t.make).bind(b);

  b.set_prefix("eval.");
  b.add("interval", &eval.interval, "episodes between evaluations", 1, 1 << 30);
  b.add("episodes", &eval.episodes, "rollouts per evaluation", 1, 1 << 20);
  b.add("random_on_train_env", &eval.random_on_train_env,
        "random-goal evaluation on the training env (Quirk A25)");
  b.add("early_stop", &eval.early_stop,
        "freeze phi and the low level once the last early_stop_window hard-goal rates average "
        ">= early_stop_success");
  b.add("early_stop_window", &eval.early_stop_window, "evaluations averaged by early_stop", 1,
        1 << 20);
  b.add("early_stop_success", &eval.early_stop_success,
        "mean hard-goal success at which early_stop freezes", 0.0, 1.0);
  b.add("early_stop_episode", &eval.early_stop_episode,
        "with early_stop, also freeze past this episode (0: never)", 0, 1 << 30);
  b.add("keep_all_checkpoints", &eval.keep_all_checkpoints, "keep a checkpoint per evaluation");
  b.add("phi_snapshots", &eval.phi_snapshots,
        "keep phi's weights at every evaluation (checkpoints/phi-step-N.ckpt, a few KB each) for lesson "
        "stability");
  b.add("reach_distance", &eval.reach_distance,
        "a high-level interval reaches its subgoal when it ends within this of it in phi space "
        "(the subgoal_reach column; logging only)",
        0.0, kBig);
  b.set_prefix("");
}


void TrainConfig::validate(int episode_length) const {
  if (high.c >= episode_length)
    throw ConfigError(fmt::format("high.c = {} must be below the episode length {}", high.c,
                                  episode_length));
  // env.goal_mode = eval trains on the fixed hard goal (HESS's "single goal" runs); evaluation
  // makes its own env either way.
}

}  // namespace lesson::hrl
