#include "lesson/baselines/emi_config.h"

namespace lesson::baselines {

void EmiConfig::bind(OptionBinder& b) {
  [[maybe_unused]] constexpr double kBig = 1e12;
  b.set_prefix("emi.");
  b.add("dim", &dim, "EMI: dimension d of the state and action embeddings", 1, 1 << 10);
  b.add("phi_hidden", &phi_hidden, "EMI: hidden widths of the state embedding phi", 1, 1 << 16);
  b.add("psi_hidden", &psi_hidden, "EMI: hidden widths of the action embedding psi", 1, 1 << 16);
  b.add("error_hidden", &error_hidden, "EMI: hidden widths of the error model e(s, a)", 1, 1 << 16);
  b.add("critic_hidden", &critic_hidden, "EMI: hidden widths of the two MI discriminators", 1,
        1 << 16);
  b.add("lr", &lr, "EMI: Adam learning rate of the embedding model", 0.0, 1.0);
  b.add("batch", &batch, "EMI: embedding minibatch (one update per env step)", 2, 1 << 20);
  b.add("error_weight", &error_weight, "EMI: weight of E||e(s, a)||^2", 0.0, kBig);
  b.add("action_mi_weight", &action_mi_weight, "EMI: weight of the inverse (action) MI loss", 0.0, kBig);
  b.add("obs_mi_weight", &obs_mi_weight, "EMI: weight of the forward (next-state) MI loss", 0.0, kBig);
  b.add("kl_weight", &kl_weight, "EMI: weight of psi's Gaussian prior KL", 0.0, kBig);
  b.add("reward", &reward,
        "EMI: intrinsic reward, residual (prediction error) or diversity (to less-visited phi)",
        {"residual", "diversity"});
  b.add("eta", &eta, "EMI: r = r_env + eta * r_int / running std of r_int", 0.0, kBig);
  b.add("diversity_sigma", &diversity_sigma, "EMI: kernel width of the diversity reward", 1e-12, kBig);
  b.add("diversity_pool", &diversity_pool, "EMI: replay states drawn for the diversity reward's kernel mean",
        1, 1 << 24);
  b.set_prefix("");
}

}  // namespace lesson::baselines
