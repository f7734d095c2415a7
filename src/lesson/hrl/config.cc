#include "lesson/hrl/config.h"

#include <fmt/format.h>


namespace lesson::hrl {
namespace {

// The SAC keys of a level (high.* and flat.*), each help line led by `who`.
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

// The TD3 keys of a NOR level.
void bind_td3(OptionBinder& b, rl::Td3Config& td3, const std::string& who) {
  b.add("hidden", &td3.hidden, who + "hidden widths of the actor and each critic (two or more)", 1, 1 << 16);
  b.add("actor_lr", &td3.actor_lr, who + "actor Adam learning rate", 0.0, 1.0);
  b.add("critic_lr", &td3.critic_lr, who + "critic Adam learning rate", 0.0, 1.0);
  b.add("gamma", &td3.gamma, who + "discount", 0.0, 1.0);
  b.add("tau", &td3.tau, who + "target smoothing at each delayed update", 0.0, 1.0);
  b.add("policy_delay", &td3.policy_delay, who + "the actor and targets update every n-th update", 1, 1 << 20);
  b.add("target_noise", &td3.target_noise, who + "target action noise sigma (absolute units)", 0.0, 1e12);
  b.add("target_noise_clip", &td3.target_noise_clip, who + "target action noise clip", 0.0, 1e12);
}

}  // namespace

void TrainConfig::bind(OptionBinder& b, const std::vector<std::string>& methods) {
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

  b.set_prefix("flat.");
  bind_sac(b, flat.sac, "flat SAC: ");
  b.add("batch", &flat.batch, "flat SAC: batch size", 1, 1 << 20);
  b.add("buffer_size", &flat.buffer_size, "flat SAC: replay capacity (transitions)", 1, 1 << 30);
  b.add("random_steps", &flat.random_steps,
        "flat SAC: env steps of uniformly random actions before the policy acts", 0,
        10'000'000'000L);
  b.add("updates_per_step", &flat.updates_per_step,
        "flat SAC: updates per env step, once the buffer holds more than a batch", 0, 1 << 20);
  b.add("unit_actions", &flat.unit_actions,
        "flat SAC (and DCO's options): act in [-1, 1]^n, scaled to the actuator bound at the env; "
        "false: the policy's scale is the bound itself (the Ant's +-16 reaches the critic)");

  b.set_prefix("emi.");
  b.add("dim", &emi.dim, "EMI: dimension d of the state and action embeddings", 1, 1 << 10);
  b.add("phi_hidden", &emi.phi_hidden, "EMI: hidden widths of the state embedding phi", 1, 1 << 16);
  b.add("psi_hidden", &emi.psi_hidden, "EMI: hidden widths of the action embedding psi", 1, 1 << 16);
  b.add("error_hidden", &emi.error_hidden, "EMI: hidden widths of the error model e(s, a)", 1, 1 << 16);
  b.add("critic_hidden", &emi.critic_hidden, "EMI: hidden widths of the two MI discriminators", 1,
        1 << 16);
  b.add("lr", &emi.lr, "EMI: Adam learning rate of the embedding model", 0.0, 1.0);
  b.add("batch", &emi.batch, "EMI: embedding minibatch (one update per env step)", 2, 1 << 20);
  b.add("error_weight", &emi.error_weight, "EMI: weight of E||e(s, a)||^2", 0.0, kBig);
  b.add("action_mi_weight", &emi.action_mi_weight, "EMI: weight of the inverse (action) MI loss", 0.0, kBig);
  b.add("obs_mi_weight", &emi.obs_mi_weight, "EMI: weight of the forward (next-state) MI loss", 0.0, kBig);
  b.add("kl_weight", &emi.kl_weight, "EMI: weight of psi's Gaussian prior KL", 0.0, kBig);
  b.add("reward", &emi.reward,
        "EMI: intrinsic reward, residual (prediction error) or diversity (to less-visited phi)",
        {"residual", "diversity"});
  b.add("eta", &emi.eta, "EMI: r = r_env + eta * r_int / running std of r_int", 0.0, kBig);
  b.add("diversity_sigma", &emi.diversity_sigma, "EMI: kernel width of the diversity reward", 1e-12, kBig);
  b.add("diversity_pool", &emi.diversity_pool, "EMI: replay states drawn for the diversity reward's kernel mean",
        1, 1 << 24);

  b.set_prefix("nor.high_");
  bind_td3(b, nor.high, "NOR high level: ");
  b.set_prefix("nor.low_");
  bind_td3(b, nor.low, "NOR low level: ");
  b.set_prefix("nor.");
  b.add("c", &nor.c, "NOR: env steps per meta action", 1, 1 << 20);
  b.add("dim", &nor.dim, "NOR: dimension of the goal space z = f(s)", 1, 1 << 10);
  b.add("high_range", &nor.high_range, "NOR: meta actions (goals in z) lie in +-this per dimension", 0.0, kBig);
  b.add("high_noise", &nor.high_noise, "NOR: Gaussian sigma on the meta action while training", 0.0, kBig);
  b.add("random_episodes", &nor.random_episodes,
        "NOR: training episodes whose meta actions are uniform in +-high_range (the actor is not consulted)",
        0, 1 << 30);
  b.add("low_noise", &nor.low_noise, "NOR: Gaussian sigma on the low-level action, relative to its bound", 0.0, kBig);
  b.add("batch", &nor.batch, "NOR: minibatch of both levels and of the representation", 2, 1 << 20);
  b.add("low_buffer", &nor.low_buffer, "NOR: low-level replay capacity (transitions)", 1, 1 << 30);
  b.add("meta_buffer", &nor.meta_buffer, "NOR: meta-transition replay capacity", 1, 1 << 30);
  b.add("initial_episodes", &nor.initial_episodes, "NOR: episodes collected before any update", 0, 1 << 30);
  b.add("high_update_every", &nor.high_update_every, "NOR: env steps per high-level update", 1, 1 << 20);
  b.add("off_policy_correction", &nor.off_policy_correction,
        "NOR: relabel each sampled meta action with the candidate goal that best explains its low-level actions");
  b.add("correction_samples", &nor.correction_samples,
        "NOR: candidate goals drawn around f(s_end) - f(s_start) (plus that mean and the original)", 0, 1 << 16);
  b.add("f_hidden", &nor.f_hidden, "NOR: hidden widths of f (the subgoal space)", 1, 1 << 16);
  b.add("psi_hidden", &nor.psi_hidden, "NOR: hidden widths of Psi (the inverse goal model's action part)", 1, 1 << 16);
  b.add("repr_lr", &nor.repr_lr, "NOR: Adam learning rate of f and Psi", 0.0, 1.0);
  b.add("repr_tau", &nor.repr_tau, "NOR: D = tau * sum of Huber terms", 0.0, kBig);
  b.add("repr_kappa", &nor.repr_kappa, "NOR: the Huber terms' kappa", 1e-12, kBig);
  b.add("repr_memory", &nor.repr_memory, "NOR: rows of the negative memory", 1, 1 << 24);
  b.add("repr_horizon_gamma", &nor.repr_horizon_gamma, "NOR: horizon k drawn with P(k) ~ gamma^k (tail on k = c - 1)",
        0.0, 0.999999);

  b.set_prefix("dco.option_");
  bind_sac(b, dco.option, "DCO covering options: ");
  b.set_prefix("dco.");
  constexpr long kSteps = 10'000'000'000L;
  b.add("num_options", &dco.num_options, "DCO: covering options created (besides the primitive o0)", 0, 64);
  b.add("first_option_steps", &dco.first_option_steps, "DCO: env steps before the first covering option", 1, kSteps);
  b.add("option_every_steps", &dco.option_every_steps, "DCO: env steps between covering options", 1, kSteps);
  b.add("max_option_steps", &dco.max_option_steps, "DCO: a covering option runs at most this many env steps", 1,
        1 << 20);
  b.add("f_hidden", &dco.f_hidden, "DCO: hidden widths of each eigenfunction f_i", 1, 1 << 16);
  b.add("f_loss", &dco.f_loss,
        "DCO: eigenfunction loss: laplacian (Wu et al.'s objective for (1, f): E f = 0, E f^2 = delta), paper (baselines.md "
        "4.2's display; its minimiser is a constant) or code (Jinnai's, y = f(s') fixed)",
        {"laplacian", "paper", "code"});
  b.add("f_lr", &dco.f_lr, "DCO: Adam learning rate of f_i", 0.0, 1.0);
  b.add("f_window", &dco.f_window, "DCO: f_i trains on this many most recent low-level transitions", 2, 1 << 30);
  b.add("f_batches", &dco.f_batches, "DCO: minibatches f_i trains on (once, at its creation)", 1, 1 << 24);
  b.add("f_batch", &dco.f_batch, "DCO: eigenfunction minibatch", 1, 1 << 20);
  b.add("f_beta", &dco.f_beta, "DCO: weight beta of the repulsive (orthonormality) term", 0.0, kBig);
  b.add("f_delta", &dco.f_delta, "DCO: delta of the repulsive term", 0.0, kBig);
  b.add("threshold_states", &dco.threshold_states, "DCO: most recent states the f_i percentiles are taken over", 1,
        1 << 30);
  b.add("lower_quantile", &dco.lower_quantile, "DCO: an option terminates where f_i(s) < this quantile of f_i", 0.0,
        1.0);
  b.add("upper_quantile", &dco.upper_quantile, "DCO: the upper quantile of f_i (recorded; init_all ignores it)", 0.0,
        1.0);
  b.add("option_batch", &dco.option_batch, "DCO: covering options' SAC minibatch", 1, 1 << 20);
  b.add("option_update_every", &dco.option_update_every, "DCO: env steps per SAC update of each covering option", 1,
        1 << 20);
  b.add("option_initial_updates", &dco.option_initial_updates,
        "DCO: SAC updates a covering option takes on the replay at its creation", 0, 1 << 24);
  b.add("add_env_reward", &dco.add_env_reward, "DCO: covering options' reward f(s) - f(s') + r_env (the code form)");
  b.add("option_done_at_termination", &dco.option_done_at_termination,
        "DCO: covering options' targets do not bootstrap past their termination set (mask 0 where f(s') < lower)");
  b.add("high_hidden", &dco.high_hidden, "DCO: hidden widths of the DQN over options", 1, 1 << 16);
  b.add("high_lr", &dco.high_lr, "DCO: DQN Adam learning rate", 0.0, 1.0);
  b.add("high_gamma", &dco.high_gamma, "DCO: DQN discount per env step (gamma^n over an n-step option)", 0.0, 1.0);
  b.add("high_tau", &dco.high_tau, "DCO: DQN target-network smoothing per update", 0.0, 1.0);
  b.add("high_batch", &dco.high_batch, "DCO: DQN minibatch of option-level transitions", 1, 1 << 20);
  b.add("high_buffer", &dco.high_buffer, "DCO: option-level replay capacity", 1, 1 << 30);
  b.add("high_update_every", &dco.high_update_every, "DCO: env steps per DQN update", 1, 1 << 20);
  b.add("high_loss", &dco.high_loss, "DCO: DQN regression loss, huber (delta 1) or mse", {"huber", "mse"});
  b.add("epsilon_start", &dco.epsilon_start, "DCO: epsilon of the epsilon-greedy choice of option at step 0", 0.0,
        1.0);
  b.add("epsilon_end", &dco.epsilon_end, "DCO: epsilon after epsilon_steps", 0.0, 1.0);
  b.add("epsilon_steps", &dco.epsilon_steps, "DCO: env steps of the linear epsilon decay", 1, kSteps);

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
  b.set_prefix("hess.");
  hess.bind(b);
  b.set_prefix("");
}

std::vector<std::string> TrainConfig::string_keys() {
  return {"run.env", "env.goal_mode", "low.algo", "phi.method", "phi.loss", "emi.reward", "dco.f_loss",
          "dco.high_loss"};
}

void TrainConfig::validate(int episode_length) const {
  if (high.c >= episode_length)
    throw ConfigError(fmt::format("high.c = {} must be below the episode length {}", high.c,
                                  episode_length));
  // env.goal_mode = eval trains on the fixed hard goal (HESS's "single goal" runs); evaluation
  // makes its own env either way.
}

}  // namespace lesson::hrl
