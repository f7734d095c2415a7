// The `emi.*` keys: EmiConfig, with its own bind() (emi_config.cc), registered in exp/methods.cc.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "lesson/hrl/config.h"

namespace lesson::baselines {

// EMI on flat SAC (`--method emi`, baselines.md 5.4; the MuJoCo example's weights, 5.5).
struct EmiConfig final : MethodSection {
  static constexpr std::string_view kPrefix = "emi";
  int dim = 2;  // d of phi(s) and psi(a)
  std::vector<int> phi_hidden{64, 32}, psi_hidden{64}, error_hidden{256}, critic_hidden{64, 64};
  double lr = 1e-3;
  int batch = 512;            // embedding minibatch, one update per env step
  double error_weight = 1e4;  // lambda_e on E||e(s, a)||^2
  double action_mi_weight = 5e-2, obs_mi_weight = 5e-2;  // lambda_a, lambda_o
  double kl_weight = 0.1;                                // lambda_kl on psi's Gaussian prior
  std::string reward = "residual";  // residual (prediction error) or diversity [AMBIGUOUS 5.2]
  double eta = 0.1;                 // r = r_env + eta * r_int / running std(r_int) [ASSUMPTION]
  double diversity_sigma = 5.0;     // the kernel width of the diversity reward
  int diversity_pool = 1024;        // states drawn from the replay for its kbar [ASSUMPTION]

  std::unique_ptr<MethodSection> clone() const override { return std::make_unique<EmiConfig>(*this); }
  void bind(OptionBinder& binder) override;
};

}  // namespace lesson::baselines
