// The learners' arithmetic against hand-computed values and against plain LibTorch, and
// learning on small problems that a broken learner cannot solve.
#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/optim/adam.h>

#include <cmath>

#include "lesson/rl/adam.h"
#include "lesson/rl/ddpg.h"
#include "lesson/rl/mlp.h"
#include "lesson/rl/sac.h"
#include "lesson/rl/td3.h"
#include "lesson/rl/tensor_util.h"
#include "lesson/subgoal/slowness.h"

namespace lesson::rl {
namespace {

TEST(Learners, SlownessLossReferenceAndPaperByHand) {
  // k = 2, two samples.
  const auto a = torch::tensor({{0.f, 0.f}, {1.f, 1.f}});
  const auto p = torch::tensor({{0.3f, 0.4f}, {1.f, 1.f}});
  const auto n = torch::tensor({{1.f, 0.f}, {3.f, 1.f}});
  // Reference: slow = mean sq = (0.09 + 0.16)/2 = 0.125 and 0; push = max(0, 1 - (1 + 0)/2) =
  // 0.5 and max(0, 1 - 4/2) = 0. Loss = (0.125 + 0.5 + 0 + 0) / 2.
  auto r = subgoal::slowness_loss(a, p, n, "reference", 1.0);
  EXPECT_NEAR(r.loss.item<double>(), 0.3125, 1e-6);
  EXPECT_NEAR(r.hinge_active.mean().item<double>(), 0.5, 1e-9);
  // Paper (Eq. 2), m = 1.5: slow = ||(0.3, 0.4)|| = 0.5 and 0; push = 1.5 - 1 = 0.5 and
  // max(0, 1.5 - 2) = 0. Loss = (0.5 + 0.5) / 2.
  auto q = subgoal::slowness_loss(a, p, n, "paper", 1.5);
  EXPECT_NEAR(q.loss.item<double>(), 0.5, 1e-5);
}

TEST(Learners, DistanceTransformValues) {
  Rng rng(0);
  Ddpg ddpg(3, 2, 1, 1.0, DdpgConfig{.actor_hidden = {8}, .critic_hidden = {8}}, rng);
  const auto q = ddpg.distance_to_q(torch::tensor({0.0, 1.0, 10.0, 100.0, -10.0, 1e4}));
  EXPECT_NEAR(q[0].item<double>(), 0.0, 1e-9);
  EXPECT_NEAR(q[1].item<double>(), -1.0, 1e-5);
  EXPECT_NEAR(q[2].item<double>(), -(1 - std::pow(0.99, 10)) / 0.01, 1e-3);  // -9.56
  EXPECT_NEAR(q[3].item<double>(), -63.4, 0.01);
  EXPECT_NEAR(q[4].item<double>(), 10.57, 0.01);
  EXPECT_NEAR(q[5].item<double>(), -100.0, 1e-3);  // bounded below by -1 / (1 - gamma)
}

TEST(Learners, SoftUpdateAndCopy) {
  Rng rng(1);
  ParamBuffer a, b;
  a.add_linear(3, 2, Init::kTorchDefault);
  b.add_linear(3, 2, Init::kTorchDefault);
  a.finalize(rng);
  b.finalize(rng);
  const auto before = a.flat().clone();
  a.soft_update_from(b, 0.99);
  EXPECT_TRUE(torch::allclose(a.flat(), 0.99 * before + 0.01 * b.flat(), 1e-6, 1e-7));
  a.copy_from(b);
  EXPECT_TRUE(torch::equal(a.flat(), b.flat()));
}

// Quirk A4's double step by hand: one buffer holding two "networks" (one value each), two
// updates of begin_step(2) with the first's real gradient at sub-step 0 and the second's at
// sub-step 1, zero-gradient (momentum-only) steps at the others. lr 0.1, betas 0.9/0.999:
//   p0: g = 0.5, 0 | 0.25, 0   m = 0.05, 0.045, 0.0655, 0.05895     p = 0.9, 0.832994, 0.758084, 0.696723
//   p1: g = 0, -1  | 0, 2      m = 0, -0.1, -0.09, 0.119            p = 2, 2.074414, 2.131936, 2.101003
// (p -= lr * (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps) with t the step count 1..4.)
TEST(Learners, AdamSubStepsByHand) {
  Rng rng(1);
  ParamBuffer params;
  params.add_linear(1, 1, Init::kTorchDefault);  // weight, bias: two values
  params.finalize(rng);
  ASSERT_EQ(params.numel(), 2);
  FlatAdam adam(params, {.lr = 0.1});
  params.data()[0] = 1.f;
  params.data()[1] = 2.f;
  const float grads[2][2] = {{0.5f, -1.f}, {0.25f, 2.f}};
  const double want_m[2][2] = {{0.045, -0.1}, {0.05895, 0.119}};
  const double want_v[2][2] = {{0.00024975, 0.001}, {0.0003116882498, 0.004998001}};
  const double want_p[2][2] = {{0.8329941785, 2.074413681}, {0.6967230386, 2.101002757}};
  for (int u = 0; u < 2; ++u) {
    params.grad_data()[0] = grads[u][0];
    params.grad_data()[1] = grads[u][1];
    adam.begin_step(2);
    adam.apply_one_of(0, 1, /*real=*/0);
    adam.apply_one_of(1, 2, /*real=*/1);
    EXPECT_EQ(adam.steps(), 2 * (u + 1));
    for (int i = 0; i < 2; ++i) {
      // Relative 2e-5: in float, 1 - 0.999 is 0.00099998713.
      EXPECT_NEAR(adam.exp_avg()[i], want_m[u][i], 2e-5 * std::abs(want_m[u][i])) << u << " " << i;
      EXPECT_NEAR(adam.exp_avg_sq()[i], want_v[u][i], 2e-5 * want_v[u][i]) << u << " " << i;
      EXPECT_NEAR(params.data()[i], want_p[u][i], 5e-6) << "update " << u << " param " << i;
    }
  }
}

// The same double step against LibTorch's own Adam run as the reference's SAC runs its critic
// optimizer under PyTorch 1.4: zero the gradients (to zeros, not undefined), backpropagate L1,
// step; zero, backpropagate L2, step (algorithm.md Quirk A4).
TEST(Learners, AdamSubStepsMatchTwoTorchStepsWithZeroedGradients) {
  Rng rng(3);
  ParamBuffer params;
  params.add_linear(4, 3, Init::kTorchDefault);  // 15 values: "Q1" = the first 9, "Q2" the rest
  params.finalize(rng);
  const int64_t n = params.numel(), split = 9;
  torch::Tensor ref = params.flat().detach().clone().requires_grad_(true);
  torch::optim::Adam torch_adam({ref}, torch::optim::AdamOptions(1e-2));
  FlatAdam adam(params, {.lr = 1e-2});
  torch::manual_seed(4);
  for (int u = 0; u < 3; ++u) {
    const torch::Tensor g = torch::randn({n});
    const torch::Tensor mask1 = torch::arange(n) < split;
    // Ours: each range's real gradient in one sub-step.
    params.grad().copy_(g);
    adam.begin_step(2);
    adam.apply_one_of(0, split, 0);
    adam.apply_one_of(split, n, 1);
    // LibTorch's: Q1's gradient (Q2's zero), step; Q2's (Q1's zero), step.
    ref.mutable_grad() = torch::where(mask1, g, torch::zeros_like(g));
    torch_adam.step();
    ref.mutable_grad() = torch::where(mask1, torch::zeros_like(g), g);
    torch_adam.step();
    // Float rounding differs in order only (~3e-7); a missing or extra momentum step moves a
    // parameter by ~5e-3.
    EXPECT_LT((params.flat() - ref.detach()).abs().max().item<double>(), 2e-6) << "update " << u;
  }
  EXPECT_EQ(adam.steps(), 6);
}

// The flat-buffer path against torch::nn::Linear + torch::optim::Adam on identical inputs:
// forward, gradients, clipping and several Adam steps with coupled weight decay.
TEST(Learners, FlatPathMatchesPlainLibTorch) {
  Rng rng(2);
  ParamBuffer params;
  Mlp mlp(params, {5, 16, 16, 3}, Init::kTorchDefault);
  params.finalize(rng);
  FlatAdam adam(params, {.lr = 1e-2, .weight_decay = 1e-3});

  torch::nn::Linear l1(5, 16), l2(16, 16), l3(16, 3);
  std::vector<torch::nn::Linear> plain{l1, l2, l3};
  std::vector<torch::Tensor> plain_params;
  {
    torch::NoGradGuard g;
    for (int i = 0; i < 3; ++i) {
      plain[i]->weight.copy_(params.linear(i).weight);
      plain[i]->bias.copy_(params.linear(i).bias);
      plain_params.push_back(plain[i]->weight);
      plain_params.push_back(plain[i]->bias);
    }
  }
  torch::optim::Adam torch_adam(plain_params, torch::optim::AdamOptions(1e-2).weight_decay(1e-3));
  auto plain_forward = [&](const torch::Tensor& x) {
    return l3(torch::relu(l2(torch::relu(l1(x)))));
  };
  torch::manual_seed(0);
  for (int step = 0; step < 5; ++step) {
    const auto x = torch::randn({32, 5});
    const auto target = torch::randn({32, 3});
    params.zero_grad();
    const auto y = mlp.forward(x);
    ((y - target).pow(2).mean() * 50).backward();
    torch_adam.zero_grad();
    const auto y_plain = plain_forward(x);
    ((y_plain - target).pow(2).mean() * 50).backward();
    ASSERT_TRUE(torch::allclose(y, y_plain, 1e-4, 1e-5))
        << "step " << step << " max diff " << (y - y_plain).abs().max().item<float>();
    ASSERT_TRUE(torch::allclose(params.linear(0).weight.grad(), l1->weight.grad(), 1e-4, 1e-6));
    const double norm = params.clip_grad_norm(1.0);
    const double plain_norm = torch::nn::utils::clip_grad_norm_(plain_params, 1.0);
    ASSERT_NEAR(norm, plain_norm, 1e-4 * plain_norm);
    adam.step();
    torch_adam.step();
    for (int i = 0; i < 3; ++i) {
      ASSERT_TRUE(torch::allclose(params.linear(i).weight, plain[i]->weight, 1e-4, 1e-5)) << i;
      ASSERT_TRUE(torch::allclose(params.linear(i).bias, plain[i]->bias, 1e-4, 1e-5)) << i;
    }
  }
}

// The oneDNN GEMM path against LibTorch's addmm: outputs, input gradients and weight gradients
// (accumulated over two backward passes, as the flat gradient buffer does).
TEST(Learners, OneDnnLinearMatchesAddmm) {
  Rng rng(8);
  ParamBuffer a, b;
  Mlp ma(a, {29, 400, 400, 8}, Init::kTorchDefault), mb(b, {29, 400, 400, 8}, Init::kTorchDefault);
  a.finalize(rng);
  b.finalize(rng);
  b.copy_from(a);
  b.set_onednn(true);
  torch::manual_seed(1);
  for (int pass = 0; pass < 2; ++pass) {
    const auto x = torch::randn({128, 29});
    const auto xa = x.clone().requires_grad_(true), xb = x.clone().requires_grad_(true);
    const auto ya = ma.forward(xa), yb = mb.forward(xb);
    EXPECT_TRUE(torch::allclose(ya, yb, 1e-4, 1e-5)) << (ya - yb).abs().max();
    const auto w = torch::randn({128, 8});
    (ya * w).sum().backward();
    (yb * w).sum().backward();
    EXPECT_TRUE(torch::allclose(xa.grad(), xb.grad(), 1e-4, 1e-5));
    EXPECT_TRUE(torch::allclose(a.grad(), b.grad(), 1e-4, 1e-4)) << (a.grad() - b.grad()).abs().max();
  }
  // Without autograd (acting) the same numbers come out.
  torch::NoGradGuard g;
  const auto x = torch::randn({1, 29});
  EXPECT_TRUE(torch::allclose(ma.forward(x), mb.forward(x), 1e-4, 1e-5));
}

// A contextual bandit: the goal g in [-0.8, 0.8], reward -(a - g)^2, every step terminal.
// A correct DDPG learns a ~= g; a sign error or a dead actor gradient cannot.
TEST(Learners, DdpgLearnsGoalConditionedBandit) {
  Rng rng(3);
  Ddpg ddpg(1, 1, 1, 1.0, DdpgConfig{.actor_hidden = {64, 64}, .critic_hidden = {64, 64},
                                     .lr_actor = 1e-3, .lr_critic = 1e-3},
            rng);
  const int64_t b = 128;
  Rng data(4);
  for (int it = 0; it < 1500; ++it) {
    auto g = (torch::rand({b, 1}) * 1.6 - 0.8);
    auto a = torch::rand({b, 1}) * 2 - 1;
    auto r = -(a - g).pow(2);
    ddpg.update({torch::zeros({b, 1}), g, a, r, torch::zeros({b, 1}), torch::zeros({b, 1})});
    if (it % 3 == 0) ddpg.soft_update_targets();
  }
  double worst = 0;
  for (float g : {-0.7f, -0.3f, 0.f, 0.4f, 0.7f}) {
    std::vector<float> obs{0.f}, goal{g}, action(1);
    ddpg.act(obs, goal, action);
    worst = std::max<double>(worst, std::abs(action[0] - g));
  }
  EXPECT_LT(worst, 0.15);
}

TEST(Learners, SacLearnsGoalConditionedBandit) {
  Rng rng(5);
  Sac sac(1, 1, 1.0, SacConfig{.hidden = {64, 64}, .lr = 1e-3, .alpha = 0.01}, rng);
  const int64_t b = 128;
  for (int it = 0; it < 1500; ++it) {
    auto g = (torch::rand({b, 1}) * 1.6 - 0.8);
    auto a = torch::rand({b, 1}) * 2 - 1;
    auto r = -(a - g).pow(2) * 10;
    sac.update({g, a, r, g, torch::zeros({b, 1})}, rng);
  }
  double worst = 0;
  for (float g : {-0.7f, -0.3f, 0.f, 0.4f, 0.7f}) {
    std::vector<float> obs{g}, action(1);
    sac.act(obs, action, /*deterministic=*/true, rng);
    worst = std::max<double>(worst, std::abs(action[0] - g));
  }
  EXPECT_LT(worst, 0.15);
}

TEST(Learners, Td3LearnsGoalConditionedBandit) {
  Rng rng(5);
  Td3 td3(1, 1, 1.0, Td3Config{.hidden = {64, 64}, .actor_lr = 1e-3, .critic_lr = 1e-3}, rng);
  const int64_t b = 128;
  for (int it = 0; it < 1500; ++it) {
    auto g = (torch::rand({b, 1}) * 1.6 - 0.8);
    auto a = torch::rand({b, 1}) * 2 - 1;
    auto r = -(a - g).pow(2) * 10;
    td3.update({g, a, r, g, torch::zeros({b, 1})}, rng);
  }
  double worst = 0;
  for (float g : {-0.7f, -0.3f, 0.f, 0.4f, 0.7f}) {
    std::vector<float> obs{g}, action(1);
    td3.act(obs, action);
    worst = std::max<double>(worst, std::abs(action[0] - g));
  }
  EXPECT_LT(worst, 0.15);
}

// TD3 with its GEMMs on oneDNN (what NOR runs) against LibTorch's addmm: the same updates, from
// the same init and the same target noise, within float rounding. A lost or doubled gradient
// (onednn_linear writes weight gradients in place) would set them apart at once.
TEST(Learners, Td3OnOneDnnMatchesAddmm) {
  Rng init_a(9), init_b(9), noise_a(10), noise_b(10);
  const Td3Config config{.hidden = {64, 48}, .actor_lr = 1e-3, .critic_lr = 1e-3};
  Td3 a(5, 2, 1.5, config, init_a), b(5, 2, 1.5, config, init_b);
  b.use_onednn(true);
  torch::manual_seed(2);
  for (int it = 0; it < 6; ++it) {  // three actor steps, three critic-only updates
    const Td3Batch batch{torch::randn({32, 5}), torch::rand({32, 2}) * 3 - 1.5, torch::randn({32, 1}),
                         torch::randn({32, 5}), (torch::rand({32, 1}) > 0.2).to(torch::kFloat32)};
    const Td3Losses la = a.update(batch, noise_a), lb = b.update(batch, noise_b);
    EXPECT_NEAR(la.critic, lb.critic, 1e-4 * (1 + std::abs(la.critic))) << it;
    EXPECT_EQ(la.actor_step, lb.actor_step);
    if (la.actor_step) {
      EXPECT_NEAR(la.actor, lb.actor, 1e-4 * (1 + std::abs(la.actor))) << it;
    }
  }
  EXPECT_TRUE(torch::allclose(a.critic_params().flat(), b.critic_params().flat(), 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(a.actor_params().flat(), b.actor_params().flat(), 1e-4, 1e-5));
  const auto obs = torch::randn({16, 5});
  EXPECT_TRUE(torch::allclose(a.actor(obs, true), b.actor(obs, true), 1e-4, 1e-5));
  std::vector<float> x{0.1f, -0.2f, 0.3f, 0.f, 1.f}, act_a(2), act_b(2);
  a.act(x, act_a);
  b.act(x, act_b);
  EXPECT_NEAR(act_a[0], act_b[0], 1e-5);
  EXPECT_NEAR(act_a[1], act_b[1], 1e-5);
}

// The critics regress onto r where mask = 0 (Huber: exact at the fixed point); the actor and the
// targets move on every second update only; the actor's output stays in the action box.
TEST(Learners, Td3DelaysTheActorAndTargetsAndRegressesOntoTheReward) {
  Rng rng(6);
  Td3 td3(2, 1, 2.0, Td3Config{.hidden = {32, 32}, .critic_lr = 3e-3}, rng);
  const auto obs = torch::tensor({{0.f, 1.f}, {1.f, 0.f}});
  const auto act = torch::tensor({{0.5f}, {-0.5f}});
  const auto r = torch::tensor({{-2.f}, {3.f}});
  const Td3Batch batch{obs, act, r, obs, torch::zeros({2, 1})};
  const auto first = td3.update(batch, rng);  // update 0: the critic, then the actor and targets
  EXPECT_TRUE(first.actor_step);
  EXPECT_TRUE(std::isfinite(first.actor));
  const torch::Tensor actor1 = td3.actor(obs).detach().clone(), target1 = td3.actor(obs, true).detach().clone();
  const torch::Tensor q_target1 = td3.twin_q(obs, act, true).first.detach().clone();
  const torch::Tensor q1_before = td3.twin_q(obs, act).first.detach().clone();
  const auto second = td3.update(batch, rng);  // update 1: the critic only
  EXPECT_FALSE(second.actor_step);
  EXPECT_TRUE(std::isnan(second.actor));
  EXPECT_TRUE(td3.actor(obs).equal(actor1));
  EXPECT_TRUE(td3.actor(obs, true).equal(target1));
  EXPECT_TRUE(td3.twin_q(obs, act, true).first.equal(q_target1));
  EXPECT_FALSE(td3.twin_q(obs, act).first.equal(q1_before));  // the online critic did move
  const auto third = td3.update(batch, rng);
  EXPECT_TRUE(third.actor_step);
  EXPECT_FALSE(td3.actor(obs).equal(actor1));
  EXPECT_FALSE(td3.actor(obs, true).equal(target1));
  EXPECT_FALSE(td3.twin_q(obs, act, true).first.equal(q_target1));
  EXPECT_EQ(td3.updates(), 3);
  for (int it = 0; it < 600; ++it) td3.update(batch, rng);
  auto [q1, q2] = td3.twin_q(obs, act);
  EXPECT_TRUE(torch::allclose(q1, r, 0, 0.05)) << q1;
  EXPECT_TRUE(torch::allclose(q2, r, 0, 0.05)) << q2;
  EXPECT_LE(td3.actor(torch::randn({64, 2}) * 100).abs().max().item<double>(), 2.0);
}

TEST(Learners, SacTargetWithoutBootstrapIsTheReward) {
  // mask = 0: the critic regresses onto r alone; after training Q1 and Q2 both read r.
  Rng rng(6);
  Sac sac(2, 1, 1.0, SacConfig{.hidden = {32}, .lr = 3e-3}, rng);
  const auto obs = torch::tensor({{0.f, 1.f}, {1.f, 0.f}});
  const auto act = torch::tensor({{0.5f}, {-0.5f}});
  const auto r = torch::tensor({{-2.f}, {3.f}});
  for (int it = 0; it < 400; ++it) sac.update({obs, act, r, obs, torch::zeros({2, 1})}, rng);
  auto [q1, q2] = sac.twin_q(obs, act);
  EXPECT_TRUE(torch::allclose(q1, r, 0, 0.05)) << q1;
  EXPECT_TRUE(torch::allclose(q2, r, 0, 0.05)) << q2;
}

TEST(Learners, TorchDrawsStartFromTheSameSeedInEveryTest) {
  // agent_main.cc reseeds LibTorch's default generator (seeded from the OS otherwise) as each
  // test starts, so the tests drawing inputs with torch::randn see the same ones on every run.
  const at::Generator& gen = at::detail::getDefaultCPUGenerator();
  EXPECT_EQ(gen.current_seed(), 20261223u);
  const torch::Tensor first = torch::randn({4});
  at::manual_seed(gen.current_seed());
  EXPECT_TRUE(first.equal(torch::randn({4})));
}

TEST(Learners, SacLogProbMatchesTheSquashedGaussianDensity) {
  Rng rng(7);
  Sac sac(3, 2, 10.0, SacConfig{.hidden = {16}}, rng);
  // Fixed, small observations keep u = mean + std * eps away from tanh's flat tails, where
  // 1 - (a / scale)^2 recomputed from the float action loses every digit and the check below
  // would test float rounding, not the density (it did so on 1 in 40 draws of random inputs).
  const auto obs = torch::linspace(-0.3, 0.3, 12).reshape({4, 3});
  const auto eps = torch::zeros({4, 2});
  auto [a, log_prob] = sac.sample(obs, eps);
  // With eps = 0, u = mean: log N(u; mean, std) = -log std - log sqrt(2 pi); the action is the
  // deterministic one.
  EXPECT_TRUE(torch::allclose(a, sac.mean_action(obs), 1e-6, 1e-6));
  auto eps1 = torch::ones({4, 2});
  auto [a1, lp1] = sac.sample(obs, eps1);
  ASSERT_LT(a1.abs().max().item<double>(), 0.9 * 10.0) << "the check needs unsaturated actions";
  // Moving eps from 0 to 1 changes the Gaussian part by -1/2 per dim: check via the Jacobian.
  auto jac = [](const torch::Tensor& act) {
    const torch::Tensor t = act.to(torch::kDouble) / 10.0;
    return torch::log(10.0 * (1 - t.pow(2)) + 1e-6).sum(1, true);
  };
  const torch::Tensor change = (lp1.to(torch::kDouble) + jac(a1)) -
                               (log_prob.to(torch::kDouble) + jac(a));
  EXPECT_TRUE(torch::allclose(change, torch::full({4, 1}, -1.0, torch::kDouble), 1e-4, 1e-4))
      << change;
}

}  // namespace
}  // namespace lesson::rl
