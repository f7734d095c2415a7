#include "lesson/baselines/nor_config.h"

namespace lesson::baselines {

namespace {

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

void NorConfig::bind(OptionBinder& b) {
  [[maybe_unused]] constexpr double kBig = 1e12;
  b.set_prefix("nor.high_");
  bind_td3(b, high, "NOR high level: ");
  b.set_prefix("nor.low_");
  bind_td3(b, low, "NOR low level: ");
  b.set_prefix("nor.");
  b.add("c", &c, "NOR: env steps per meta action", 1, 1 << 20);
  b.add("dim", &dim, "NOR: dimension of the goal space z = f(s)", 1, 1 << 10);
  b.add("high_range", &high_range, "NOR: meta actions (goals in z) lie in +-this per dimension", 0.0, kBig);
  b.add("high_noise", &high_noise, "NOR: Gaussian sigma on the meta action while training", 0.0, kBig);
  b.add("random_episodes", &random_episodes,
        "NOR: training episodes whose meta actions are uniform in +-high_range (the actor is not consulted)",
        0, 1 << 30);
  b.add("low_noise", &low_noise, "NOR: Gaussian sigma on the low-level action, relative to its bound", 0.0, kBig);
  b.add("batch", &batch, "NOR: minibatch of both levels and of the representation", 2, 1 << 20);
  b.add("low_buffer", &low_buffer, "NOR: low-level replay capacity (transitions)", 1, 1 << 30);
  b.add("meta_buffer", &meta_buffer, "NOR: meta-transition replay capacity", 1, 1 << 30);
  b.add("initial_episodes", &initial_episodes, "NOR: episodes collected before any update", 0, 1 << 30);
  b.add("high_update_every", &high_update_every, "NOR: env steps per high-level update", 1, 1 << 20);
  b.add("off_policy_correction", &off_policy_correction,
        "NOR: relabel each sampled meta action with the candidate goal that best explains its low-level actions");
  b.add("correction_samples", &correction_samples,
        "NOR: candidate goals drawn around f(s_end) - f(s_start) (plus that mean and the original)", 0, 1 << 16);
  b.add("f_hidden", &f_hidden, "NOR: hidden widths of f (the subgoal space)", 1, 1 << 16);
  b.add("psi_hidden", &psi_hidden, "NOR: hidden widths of Psi (the inverse goal model's action part)", 1, 1 << 16);
  b.add("repr_lr", &repr_lr, "NOR: Adam learning rate of f and Psi", 0.0, 1.0);
  b.add("repr_tau", &repr_tau, "NOR: D = tau * sum of Huber terms", 0.0, kBig);
  b.add("repr_kappa", &repr_kappa, "NOR: the Huber terms' kappa", 1e-12, kBig);
  b.add("repr_memory", &repr_memory, "NOR: rows of the negative memory", 1, 1 << 24);
  b.add("repr_horizon_gamma", &repr_horizon_gamma, "NOR: horizon k drawn with P(k) ~ gamma^k (tail on k = c - 1)",
        0.0, 0.999999);
  b.set_prefix("");
}

}  // namespace lesson::baselines
