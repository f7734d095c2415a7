// Sub-command registration for the `lesson` CLI. Each group adds its commands to the app.
#pragma once

#include <CLI/CLI.hpp>

namespace lesson::cli {

void add_env_commands(CLI::App& app);
void add_bench_commands(CLI::App& app);
void add_train_commands(CLI::App& app);
void add_bench_train_command(CLI::App* bench);
void add_experiment_commands(CLI::App& app);
void add_analysis_commands(CLI::App& app);

}  // namespace lesson::cli
