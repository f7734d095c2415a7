// Every fast path against the plain LibTorch path on the same inputs: the hand-written MLP
// passes against autograd, the hand-written DDPG update against the autograd update, and the
// two-thread update against the one-thread one (bit for bit).
#include <gtest/gtest.h>

#include <ATen/core/grad_mode.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "lesson/rl/ddpg.h"
#include "lesson/rl/fast/raw_mlp.h"
#include "lesson/concurrency/worker.h"
#include "lesson/rl/sac.h"
#include "lesson/subgoal/slowness.h"

namespace lesson::rl {
namespace {

torch::Tensor view(const float* p, int64_t rows, int64_t cols) {
  return torch::from_blob(const_cast<float*>(p), {rows, cols}, torch::kFloat32);
}

// Forward, input gradient (a column range), and weight gradients in all three modes.
TEST(FastPath, MlpPassMatchesAutograd) {
  Rng rng(11);
  ParamBuffer a, b;
  Mlp ma(a, {37, 400, 400, 3}, Init::kTorchDefault), mb(b, {37, 400, 400, 3}, Init::kTorchDefault);
  a.finalize(rng);
  b.finalize(rng);
  b.copy_from(a);
  torch::manual_seed(3);
  const auto x = torch::randn({128, 37});
  const auto gy = torch::randn({128, 3});

  const auto xa = x.clone().requires_grad_(true);
  const auto ya = ma.forward(xa);
  (ya * gy).sum().backward();

  MlpPass pass;
  const float* yb = pass.forward(mb, x.data_ptr<float>(), 128);
  EXPECT_TRUE(torch::allclose(ya, view(yb, 128, 3), 1e-4, 1e-5));
  std::vector<float> gx(128 * 5);
  b.grad().fill_(7.f);  // overwritten, not added to
  pass.backward(gy.data_ptr<float>(), WeightGrads::kOverwrite, gx.data(), 30, 5);
  EXPECT_TRUE(torch::allclose(xa.grad().narrow(1, 30, 5), view(gx.data(), 128, 5), 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(a.grad(), b.grad(), 1e-4, 1e-4)) << (a.grad() - b.grad()).abs().max();

  pass.backward(gy.data_ptr<float>(), WeightGrads::kAccumulate);
  EXPECT_TRUE(torch::allclose(2 * a.grad(), b.grad(), 1e-4, 1e-4));
  const auto before = b.grad().clone();
  pass.backward(gy.data_ptr<float>(), WeightGrads::kNone, gx.data(), 0, 5);
  EXPECT_TRUE(torch::equal(before, b.grad()));
  EXPECT_TRUE(torch::allclose(xa.grad().narrow(1, 0, 5), view(gx.data(), 128, 5), 1e-4, 1e-5));

  // Batch 1 (acting) gives the same numbers as the no-grad forward.
  torch::NoGradGuard no_grad;
  const auto x1 = torch::randn({1, 37});
  EXPECT_TRUE(torch::allclose(ma.forward(x1), view(pass.forward(mb, x1.data_ptr<float>(), 1), 1, 3),
                              1e-4, 1e-5));
}

struct Batch {
  torch::Tensor obs, goal, action, reward, next_obs, not_done;
  LowBatch tensors() const { return {obs, goal, action, reward, next_obs, not_done}; }
  RawLowBatch raw() const {
    return {obs.data_ptr<float>(),      goal.data_ptr<float>(),     action.data_ptr<float>(),
            reward.data_ptr<float>(),   next_obs.data_ptr<float>(), not_done.data_ptr<float>(),
            static_cast<int>(obs.size(0))};
  }
};

Batch random_batch(int n, int obs, int goal, int act, double a_max) {
  return {torch::randn({n, obs}), torch::randn({n, goal}),
          (torch::rand({n, act}) * 2 - 1) * a_max, -torch::rand({n, 1}) * 3,
          torch::randn({n, obs}), (torch::rand({n, 1}) > 0.2).to(torch::kFloat32)};
}

DdpgConfig small_config(double action_l2) {
  return {.actor_hidden = {64, 64}, .critic_hidden = {64, 64, 64}, .lr_actor = 1e-3,
          .lr_critic = 1e-3, .critic_weight_decay = 1e-5, .action_l2 = action_l2};
}

void expect_same_bits(ParamBuffer& a, ParamBuffer& b, const char* what) {
  EXPECT_TRUE(torch::equal(a.flat(), b.flat())) << what;
}

// A SAC batch (reward in [-reward_scale, 0]; mask 0 with probability 0.1, or all ones).
struct SacBatchData {
  torch::Tensor obs, action, reward, next_obs, mask;
  SacBatch tensors() const { return {obs, action, reward, next_obs, mask}; }
  RawSacBatch raw() const {
    return {obs.data_ptr<float>(),      action.data_ptr<float>(), reward.data_ptr<float>(),
            next_obs.data_ptr<float>(), mask.data_ptr<float>(),   static_cast<int>(obs.size(0))};
  }
};

SacBatchData random_sac_batch(int n, int obs, int act, double a_max, double reward_scale,
                              bool some_terminal) {
  SacBatchData d;
  d.obs = torch::randn({n, obs});
  d.next_obs = torch::randn({n, obs});
  d.action = (torch::rand({n, act}) * 2 - 1) * a_max;
  d.reward = -torch::rand({n, 1}) * reward_scale;
  d.mask = some_terminal ? (torch::rand({n, 1}) > 0.1).to(torch::kFloat32) : torch::ones({n, 1});
  return d;
}

void expect_close(ParamBuffer& a, ParamBuffer& b, double tol, const char* what) {
  EXPECT_TRUE(torch::allclose(a.flat(), b.flat(), tol, tol))
      << what << ": max diff " << (a.flat() - b.flat()).abs().max().item<double>();
}

// The hand-written update against the autograd update over several steps (Adam, clipping,
// weight decay, targets), with and without the action penalty.
TEST(FastPath, DdpgRawUpdateMatchesAutograd) {
  for (double l2 : {0.0, 0.5}) {
    Rng r1(21), r2(21);
    const double a_max = 3.0;
    Ddpg plain(9, 2, 4, a_max, small_config(l2), r1), fast(9, 2, 4, a_max, small_config(l2), r2);
    torch::manual_seed(5);
    for (int it = 0; it < 6; ++it) {
      const Batch b = random_batch(128, 9, 2, 4, a_max);
      const LowLosses lp = plain.update(b.tensors());
      const LowLosses lf = fast.update_raw(b.raw(), nullptr, /*soft_update=*/true);
      EXPECT_NEAR(lp.actor, lf.actor, 1e-4 * (1 + std::abs(lp.actor)));
      EXPECT_NEAR(lp.critic, lf.critic, 1e-4 * (1 + std::abs(lp.critic)));
      EXPECT_NEAR(lp.q_mean, lf.q_mean, 1e-4 * (1 + std::abs(lp.q_mean)));
      plain.soft_update_targets();
    }
    expect_close(plain.actor_params(), fast.actor_params(), 1e-4, "actor");
    expect_close(plain.critic_params(), fast.critic_params(), 1e-4, "critic");
    expect_close(plain.critic_target_params(), fast.critic_target_params(), 1e-4, "critic target");
    expect_close(plain.actor_target_params(), fast.actor_target_params(), 1e-4, "actor target");
    // A changed parameter shows the comparison has teeth.
    EXPECT_FALSE(torch::allclose(plain.actor_params().flat(), plain.actor_target_params().flat()));
  }
}

// The two-thread update (critic step on the worker) gives the same bits as one thread.
TEST(FastPath, DdpgTwoThreadsSameBitsAsOne) {
  Rng r1(31), r2(31);
  Ddpg one(9, 2, 4, 1.0, DdpgConfig{}, r1), two(9, 2, 4, 1.0, DdpgConfig{}, r2);
  concurrency::Worker worker;
  torch::manual_seed(6);
  for (int it = 0; it < 4; ++it) {
    const Batch b = random_batch(128, 9, 2, 4, 1.0);
    const LowLosses l1 = one.update_raw(b.raw(), nullptr, it % 2 == 0);
    const uint64_t jobs = worker.jobs_finished();
    const LowLosses l2 = two.update_raw(b.raw(), &worker, it % 2 == 0);
    worker.wait();
    EXPECT_GT(worker.jobs_finished(), jobs) << "the two-thread update left its worker idle";
    EXPECT_EQ(l1.actor, l2.actor);
    EXPECT_EQ(l1.critic, l2.critic);
  }
  expect_same_bits(one.actor_params(), two.actor_params(), "actor");
  expect_same_bits(one.critic_params(), two.critic_params(), "critic");
  expect_same_bits(one.critic_target_params(), two.critic_target_params(), "critic target");
}

// SAC's hand-written update against the autograd update: the same draws, losses and
// parameters (policy, both critics, the target) after several steps, with the target clamp.
TEST(FastPath, SacRawUpdateMatchesAutograd) {
  for (double low : {-std::numeric_limits<double>::infinity(), -2.0}) {
    // The clamp, and the reference's two critic steps (Quirk A4) where it is on.
    const bool separate = low > -10;
    SacConfig config{.hidden = {64, 64}, .lr = 1e-3, .target_low = low, .target_high = 0.0,
                     .separate_critic_steps = separate};
    Rng i1(51), i2(51);
    Sac plain(11, 3, 2.5, config, i1), fast(11, 3, 2.5, config, i2);
    Rng r1(52), r2(52);
    torch::manual_seed(8);
    for (int it = 0; it < 5; ++it) {
      const SacBatchData d = random_sac_batch(128, 11, 3, 2.5, 2.0, /*some_terminal=*/true);
      const SacLosses a = plain.update(d.tensors(), r1);
      const SacLosses b = fast.update_raw(d.raw(), r2);
      EXPECT_NEAR(a.critic, b.critic, 1e-4 * (1 + std::abs(a.critic)));
      EXPECT_NEAR(a.policy, b.policy, 1e-4 * (1 + std::abs(a.policy)));
      EXPECT_NEAR(a.q_mean, b.q_mean, 1e-4 * (1 + std::abs(a.q_mean)));
      EXPECT_NEAR(a.log_prob, b.log_prob, 1e-4 * (1 + std::abs(a.log_prob)));
    }
    EXPECT_EQ(r1.state().words[0], r2.state().words[0]);  // the same draws
    EXPECT_EQ(plain.critic_optimizer().steps(), separate ? 10 : 5);
    EXPECT_EQ(fast.critic_optimizer().steps(), separate ? 10 : 5);
    EXPECT_EQ(fast.policy_optimizer().steps(), 5);
    expect_close(plain.policy_params(), fast.policy_params(), 1e-4, "policy");
    expect_close(plain.critic_params(), fast.critic_params(), 1e-4, "critic");
    expect_close(plain.target_params(), fast.target_params(), 1e-4, "target");
    // Acting: the deterministic and the sampled action.
    fast.use_raw(true);
    std::vector<float> x(11, 0.3f), ua(3), ub(3);
    Rng a1(7), a2(7);
    for (bool det : {true, false}) {
      plain.act(x, ua, det, a1);
      fast.act(x, ub, det, a2);
      for (int j = 0; j < 3; ++j) EXPECT_NEAR(ua[j], ub[j], 1e-4);
    }
  }
}

// phi's hand-written triplet update against the autograd one, both loss variants: the same
// statistics and the same parameters after several Adam steps; and the same encodings.
TEST(FastPath, SlownessRawUpdateMatchesAutograd) {
  const EpisodeLayout layout{40, 7, 2, 3, 0};
  EpisodeReplay replay(4, layout);
  torch::manual_seed(9);
  for (int e = 0; e < 3; ++e) {
    Episode ep;
    ep.resize(layout);
    const auto obs = torch::randn({layout.T + 1, layout.obs_dim}).cumsum(0) * 0.3;
    std::copy_n(obs.data_ptr<float>(), ep.obs.size(), ep.obs.begin());
    replay.store(ep);
  }
  for (const char* loss : {"reference", "paper"}) {
    subgoal::SlownessConfig config{.hidden = {32, 32}, .lr = 3e-3, .batch = 50, .c = 5,
                                   .loss = loss, .margin = 2.0};
    Rng i1(41), i2(41);
    subgoal::Slowness plain(7, config, i1), fast(7, config, i2);
    fast.use_raw(true);
    Rng s1(42), s2(42);
    for (int it = 0; it < 5; ++it) {
      const subgoal::UpdateStats a = plain.update(replay, s1), b = fast.update(replay, s2);
      EXPECT_NEAR(a.loss, b.loss, 1e-5 * (1 + a.loss)) << loss;
      EXPECT_NEAR(a.slowness, b.slowness, 1e-5 * (1 + a.slowness)) << loss;
      EXPECT_NEAR(a.push, b.push, 1e-5 * (1 + a.push)) << loss;
      EXPECT_EQ(a.hinge_active, b.hinge_active) << loss;
      // The gradients, not the parameters: the loss is invariant to translating phi, so the
      // output bias (and the bias of any always-active unit) has a zero gradient up to
      // rounding, which Adam turns into steps of either sign.
      const double scale = plain.params().grad().abs().max().item<double>();
      EXPECT_TRUE(torch::allclose(plain.params().grad(), fast.params().grad(), 1e-3, 1e-5 * scale))
          << loss << " step " << it;
    }
    std::vector<float> ea(2 * 5), eb(2 * 5);
    plain.encode(replay.obs(0, 0), 5, ea.data());
    fast.encode(replay.obs(0, 0), 5, eb.data());
    // Encodings agree up to their common offset.
    for (size_t i = 2; i < ea.size(); ++i)
      EXPECT_NEAR(ea[i] - ea[i % 2], eb[i] - eb[i % 2], 1e-5);
  }
}

// SAC with its pieces shared with the worker gives the same bits as without it, whichever
// thread takes which piece (the worker starts at once, or after a job already queued, as the
// env step is in the trainer).
TEST(FastPath, SacTwoThreadsSameBitsAsOne) {
  for (bool separate : {false, true}) {
  const SacConfig config{.separate_critic_steps = separate};
  Rng i1(61), i2(61);
  Sac one(11, 3, 2.5, config, i1), two(11, 3, 2.5, config, i2);
  concurrency::Worker worker;
  Rng r1(62), r2(62);
  torch::manual_seed(10);
  for (int it = 0; it < 8; ++it) {
    const SacBatchData d = random_sac_batch(128, 11, 3, 1.0, 1.0, /*some_terminal=*/false);
    const RawSacBatch b = d.raw();
    int busy = 0;
    const uint64_t jobs = worker.jobs_finished();
    worker.submit([&, it] {
      busy = 1;
      std::this_thread::sleep_for(std::chrono::microseconds(100 * (it % 4)));
    });
    const SacLosses a = one.update_raw(b, r1), c = two.update_raw(b, r2, &worker);
    worker.wait();
    EXPECT_EQ(busy, 1);
    // The test's own job and at least one of the update's.
    EXPECT_GT(worker.jobs_finished(), jobs + 1) << "the two-thread update left its worker idle";
    EXPECT_EQ(a.critic, c.critic);
    EXPECT_EQ(a.policy, c.policy);
  }
  expect_same_bits(one.policy_params(), two.policy_params(), "policy");
  expect_same_bits(one.critic_params(), two.critic_params(), "critic");
  expect_same_bits(one.target_params(), two.target_params(), "target");
  }
}

// The two critic steps change the update in the way Adam's arithmetic says. A first Adam step
// moves each parameter by lr (sign of its gradient), so after one update from the same start:
// joint, every critic parameter by lr; separate, Q1 by lr (real step) + 0.670 lr (momentum
// step at t = 2: 0.09 g / 0.19 over sqrt(0.000999 g^2 / 0.001999)) and Q2 by 0 (m = 0 at t = 1)
// + 0.744 lr (its real step at t = 2: 0.1 g / 0.19 over sqrt(0.001 g^2 / 0.001999)).
TEST(FastPath, SacSeparateCriticStepsMoveEachQAsAdamSays) {
  Rng i1(71), i2(71);
  Sac joint(11, 3, 2.5, SacConfig{}, i1),
      separate(11, 3, 2.5, SacConfig{.separate_critic_steps = true}, i2);
  Rng r1(72), r2(72);
  torch::manual_seed(11);
  const SacBatchData d = random_sac_batch(128, 11, 3, 2.5, 2.0, /*some_terminal=*/false);
  const auto before = joint.critic_params().flat().clone();
  const SacLosses a = joint.update_raw(d.raw(), r1), b = separate.update_raw(d.raw(), r2);
  EXPECT_EQ(a.critic, b.critic);  // the losses are of the parameters before the step
  const int64_t half = before.numel() / 2;  // Q1 then Q2, the same shape
  auto moved = [&](Sac& s, int64_t from, int64_t n) {
    return (s.critic_params().flat().narrow(0, from, n) - before.narrow(0, from, n))
        .abs().sum().item<double>();
  };
  const double q1_ratio = moved(separate, 0, half) / moved(joint, 0, half);
  const double q2_ratio = moved(separate, half, half) / moved(joint, half, half);
  EXPECT_NEAR(q1_ratio, 1.670, 0.01);
  EXPECT_NEAR(q2_ratio, 0.744, 0.01);
}

}  // namespace
}  // namespace lesson::rl
