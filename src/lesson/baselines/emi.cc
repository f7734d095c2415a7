#include "lesson/baselines/emi.h"

#include <c10/core/InferenceMode.h>
#include <torch/linalg.h>

#include <algorithm>
#include <cmath>

namespace lesson::baselines {

torch::Tensor jsd_mi_loss(const torch::Tensor& joint, const torch::Tensor& marginal) {
  return torch::softplus(-joint).mean() + torch::softplus(marginal).mean();
}

torch::Tensor gaussian_prior_kl(const torch::Tensor& x) {
  const int64_t n = x.size(0), d = x.size(1);
  const torch::Tensor mu = x.mean(0);
  const torch::Tensor centred = x - mu;
  torch::Tensor cov = centred.t().mm(centred) / static_cast<double>(n - 1);
  cov = (cov + cov.t()) * 0.5;
  const torch::Tensor eig = torch::linalg::eigvalsh(cov, "L").clamp_min(1e-6);
  return 0.5 * (eig.sum() + mu.pow(2).sum() - static_cast<double>(d) - eig.log().sum());
}

torch::Tensor half_rotated(const torch::Tensor& x) { return torch::roll(x, {-(x.size(0) / 2)}, {0}); }

EmiLoss emi_loss(const torch::Tensor& phi_s, const torch::Tensor& phi_next, const torch::Tensor& psi,
                 const torch::Tensor& err, const torch::Tensor& t_action_joint,
                 const torch::Tensor& t_action_marginal, const torch::Tensor& t_obs_joint,
                 const torch::Tensor& t_obs_marginal, const EmiWeights& w) {
  EmiLoss l;
  l.residual = (phi_next - phi_s - psi - err).pow(2).sum(1).mean();
  l.error = err.pow(2).sum(1).mean();
  l.action_mi = jsd_mi_loss(t_action_joint, t_action_marginal);
  l.obs_mi = jsd_mi_loss(t_obs_joint, t_obs_marginal);
  l.kl = gaussian_prior_kl(psi);
  l.total = l.residual + w.error * l.error + w.action_mi * l.action_mi + w.obs_mi * l.obs_mi +
            w.kl * l.kl;
  return l;
}

void RunningMoments::add(double x) {
  count += 1;
  const double delta = x - mean;
  mean += delta / count;
  m2 += delta * (x - mean);
}

double RunningMoments::std() const {
  if (count < 2) return 1.0;
  const double s = std::sqrt(m2 / count);
  return s > 0 ? s : 1.0;
}

namespace {

// EMI's state embedding phi, seen as a representation.
class EmiSpace final : public subgoal::Space {
 public:
  EmiSpace(const rl::Mlp& phi, int obs_dim) : phi_(phi), obs_dim_(obs_dim) {}
  std::string name() const override { return "emi phi"; }
  int dim() const override { return phi_.out_dim(); }
  void encode(const float* obs, int n, float* out) const override {
    c10::InferenceMode guard;
    const torch::Tensor z =
        phi_.forward(torch::from_blob(const_cast<float*>(obs), {n, obs_dim_}, torch::kFloat32)).contiguous();
    std::copy_n(z.data_ptr<float>(), static_cast<size_t>(n) * dim(), out);
  }

 private:
  const rl::Mlp& phi_;
  int obs_dim_;
};

}  // namespace

MemoryEstimate Emi::memory_estimate(const hrl::TrainConfig& c, const envs::EnvSpec& env) {
  const double s = double(env.observation.dim()), a = double(env.action.dim()), d = c.section<EmiConfig>().dim;
  MemoryEstimate e;
  e.nets("emi.phi_hidden", s, c.section<EmiConfig>().phi_hidden, d, 1);
  e.nets("emi.psi_hidden", a, c.section<EmiConfig>().psi_hidden, 2 * d, 1);
  e.nets("emi.error_hidden", s + a, c.section<EmiConfig>().error_hidden, d, 1);
  e.nets("emi.critic_hidden: two discriminators", 2 * d, c.section<EmiConfig>().critic_hidden, 1, 2);
  return e;
}

Emi::Emi(int obs_dim, int act_dim, double action_max, const EmiConfig& config, Rng& init_rng)
    : config_(config),
      obs_dim_(obs_dim),
      act_dim_(act_dim),
      action_max_(action_max),
      adam_(params_, {.lr = config.lr}) {
  using rl::Init;
  using rl::mlp_dims;
  const int d = config.dim;
  phi_ = rl::Mlp(params_, mlp_dims(obs_dim, config.phi_hidden, d), Init::kTorchDefault);
  psi_ = rl::Mlp(params_, mlp_dims(act_dim, config.psi_hidden, d), Init::kTorchDefault);
  error_ = rl::Mlp(params_, mlp_dims(obs_dim + act_dim, config.error_hidden, d), Init::kTorchDefault);
  t_action_ = rl::Mlp(params_, mlp_dims(3 * d, config.critic_hidden, 1), Init::kTorchDefault);
  t_obs_ = rl::Mlp(params_, mlp_dims(3 * d, config.critic_hidden, 1), Init::kTorchDefault);
  params_.finalize(init_rng);
  space_ = std::make_unique<EmiSpace>(phi_, obs_dim);
}

Emi::Embedded Emi::embed(const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& next) const {
  const int64_t n = s.size(0);
  const torch::Tensor clipped = a.clamp(-action_max_, action_max_);
  const torch::Tensor both = phi_.forward(torch::cat({s, next}, 0));
  return {both.narrow(0, 0, n), both.narrow(0, n, n), psi_.forward(clipped),
          error_.forward(torch::cat({s, clipped}, 1))};
}

EmiLoss Emi::loss(const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& next) const {
  const Embedded e = embed(s, a, next);
  auto t = [](const rl::Mlp& net, const torch::Tensor& x, const torch::Tensor& y, const torch::Tensor& z) {
    return net.forward(torch::cat({x, y, z}, 1));
  };
  // Inverse MI I([phi(s), phi(s')]; psi(a)) and forward MI I([phi(s), psi(a)]; phi(s')): the
  // marginal tuples take psi, resp. phi(s'), from the row half a batch away.
  return emi_loss(e.phi_s, e.phi_next, e.psi, e.err, t(t_action_, e.phi_s, e.phi_next, e.psi),
                  t(t_action_, e.phi_s, e.phi_next, half_rotated(e.psi)),
                  t(t_obs_, e.phi_s, e.psi, e.phi_next), t(t_obs_, e.phi_s, e.psi, half_rotated(e.phi_next)),
                  {.error = config_.error_weight,
                   .action_mi = config_.action_mi_weight,
                   .obs_mi = config_.obs_mi_weight,
                   .kl = config_.kl_weight});
}

torch::Tensor Emi::intrinsic(const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& next,
                             const torch::Tensor& pool) const {
  c10::InferenceMode guard;
  if (config_.reward == "diversity") {
    const torch::Tensor both = phi_.forward(torch::cat({s, next}, 0));
    const torch::Tensor anchors = phi_.forward(pool);
    // kbar(z) = mean_j exp(-||z - phi(s_j)||^2 / (2 sigma^2)) over the pool.
    const torch::Tensor k =
        (-torch::cdist(both, anchors).pow(2) / (2 * config_.diversity_sigma * config_.diversity_sigma))
            .exp()
            .mean(1);
    const int64_t n = s.size(0);
    return k.narrow(0, 0, n) - k.narrow(0, n, n);
  }
  const Embedded e = embed(s, a, next);
  return (e.phi_next - e.phi_s - e.psi - e.err).pow(2).sum(1);
}

torch::Tensor Emi::states(std::vector<float>& x, int n) const {
  const int64_t width = static_cast<int64_t>(x.size()) / n;
  return torch::from_blob(x.data(), {n, width}, torch::kFloat32).narrow(1, 0, obs_dim_).contiguous();
}

Bonus::Stats Emi::learn(const rl::TransitionReplay& replay, Rng& rng) {
  const int n = config_.batch;
  replay.sample(n, rng, scratch_, rl::SampleOrder::kShuffled);  // marginals pair row b with b + n/2
  const torch::Tensor a = torch::from_blob(scratch_.action.data(), {n, act_dim_}, torch::kFloat32);
  const EmiLoss l = loss(states(scratch_.obs, n), a, states(scratch_.next_obs, n));
  params_.zero_grad();
  l.total.backward();
  adam_.step();
  return {l.total.item<double>()};
}

double Emi::reshape(rl::TransitionReplay::Batch& batch, int n, const rl::TransitionReplay& replay, Rng& rng) {
  torch::Tensor pool;
  if (config_.reward == "diversity") {
    const int m = std::min(config_.diversity_pool, replay.size());
    replay.sample(m, rng, pool_);
    pool = states(pool_.obs, m);
  }
  const torch::Tensor a = torch::from_blob(batch.action.data(), {n, act_dim_}, torch::kFloat32);
  const torch::Tensor r = intrinsic(states(batch.obs, n), a, states(batch.next_obs, n), pool).contiguous();
  const float* ri = r.data_ptr<float>();
  for (int i = 0; i < n; ++i) moments_.add(ri[i]);
  const double scale = config_.eta / moments_.std();
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const float bonus = static_cast<float>(scale * ri[i]);
    batch.reward[i] += bonus;
    sum += bonus;
  }
  return sum / n;
}

void Emi::state(rl::StateIo& io) {
  io.params("params", params_);
  io.adam("adam", adam_);
  std::vector<double> m{moments_.count, moments_.mean, moments_.m2};
  io.doubles("moments", m);
  if (io.loading()) {
    if (m.size() != 3 || !(m[0] >= 0) || !std::isfinite(m[1]) || !(m[2] >= 0))
      throw rl::CorruptState("emi.moments: not a count, a mean and a sum of squares");
    moments_ = {m[0], m[1], m[2]};
  }
}

std::unique_ptr<Bonus> make_emi(const hrl::TrainConfig& config, int obs_dim, int act_dim, double action_max,
                                Rng& init_rng) {
  auto emi = std::make_unique<Emi>(obs_dim, act_dim, action_max, config.section<EmiConfig>(), init_rng);
  emi->params().set_onednn(config.run.onednn);
  return emi;
}

}  // namespace lesson::baselines
