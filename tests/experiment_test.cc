// Experiment tools: confidence bands, seed lists, and a real PNG from gnuplot.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <pthread.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <set>
#include <thread>
#include <vector>
#include <nlohmann/json.hpp>

#include "error_of.h"
#include "lesson/baselines/flat_sac_config.h"
#include "lesson/exp/analysis.h"
#include "lesson/exp/guard.h"
#include "lesson/exp/memory.h"
#include "lesson/exp/methods.h"
#include "lesson/envs/registry.h"
#include "lesson/rl/state.h"
#include "lesson/io/archive.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/event_writer.h"
#include "lesson/exp/eval_summary.h"
#include "lesson/exp/plot.h"
#include "lesson/io/csv.h"
#include "run_util.h"
#include "lesson/exp/run.h"
#include "lesson/exp/stats.h"
#include "lesson/exp/sweep.h"
#include "lesson/subgoal/fixed_features.h"

namespace lesson::exp {
namespace {

namespace fs = std::filesystem;

TEST(Stats, MeanBandMatchesStudentT) {
  // Values 1, 2, 3: mean 2, sd 1, se 1/sqrt(3); t(0.975, 2) = 4.303.
  const MeanBand b = mean_band({1, 2, 3});
  EXPECT_DOUBLE_EQ(b.mean, 2.0);
  EXPECT_NEAR(b.high - b.mean, 4.303 / std::sqrt(3.0), 1e-9);
  EXPECT_NEAR(b.mean - b.low, 4.303 / std::sqrt(3.0), 1e-9);
  // Ten values 0..9: mean 4.5, sd 3.0277, t(9) = 2.262.
  std::vector<double> v;
  for (int i = 0; i < 10; ++i) v.push_back(i);
  const MeanBand c = mean_band(v);
  EXPECT_NEAR(c.high - c.mean, 2.262 * 3.0276503540974917 / std::sqrt(10.0), 1e-9);
  EXPECT_EQ(mean_band({5}).low, 5.0);  // one seed: no band
  EXPECT_NEAR(t_quantile_975(1000), 1.96, 0.01);
}

// --status reads each run's state from its directory: a held train.lock is a running run, with
// its steps and its last evaluation; a run without its directory is pending.
TEST(Sweep, StatusReadsEachRunFromItsDirectory) {
  const fs::path d = fs::temp_directory_path() / fmt::format("lesson_status_{}", ::getpid());
  fs::remove_all(d);
  fs::create_directories(d / "lesson-s0");
  std::ofstream(d / "sweep.json") << R"({"runs": [{"name": "lesson-s0"}, {"name": "lesson-s1"}]})";
  std::ofstream(d / "lesson-s0" / "config.toml") << "[run]\ntotal_steps = 5000\n";
  std::ofstream(d / "lesson-s0" / "progress.csv") << "episode,env_steps\n0,500\n1,1000\n";
  std::ofstream(d / "lesson-s0" / "eval.csv") << "episode,env_steps,hard_success\n1,1000,0.3\n";
  {
    const RunLock held(d / "lesson-s0" / "train.lock");
    const auto s = sweep_status(d);
    ASSERT_EQ(s.size(), 2u);
    EXPECT_EQ(s[0].state, "running");
    EXPECT_EQ(s[0].env_steps, 1000);
    EXPECT_EQ(s[0].total_steps, 5000);
    EXPECT_DOUBLE_EQ(s[0].last_hard_success, 0.3);
    EXPECT_EQ(s[1].state, "pending");
  }
  EXPECT_EQ(sweep_status(d)[0].state, "stopped");  // the lock is free, nothing finished
  std::ofstream(d / "lesson-s0" / "summary.json") << R"({"finished": true, "total_steps": 5000})";
  EXPECT_EQ(sweep_status(d)[0].state, "finished");
  // Extended to 10000 (config.toml rewritten), then killed before its own summary: not finished.
  std::ofstream(d / "lesson-s0" / "config.toml") << "[run]\ntotal_steps = 10000\n";
  EXPECT_EQ(sweep_status(d)[0].state, "stopped");
  fs::remove_all(d);
}

TEST(Sweep, SlurmSubmissionRecordsItsJobAndStatusAsksSlurm) {
  const fs::path d = fs::temp_directory_path() / fmt::format("lesson_slurm_status_{}", ::getpid());
  fs::remove_all(d);
  fs::create_directories(d / "bin");
  // Stand-ins for Slurm's commands: sbatch answers with a job id, sacct and squeue report its
  // tasks (sacct's ".batch" step and another job's task must be ignored).
  auto tool = [&](const char* name, const char* body) {
    std::ofstream(d / "bin" / name) << "#!/bin/sh\n" << body;
    fs::permissions(d / "bin" / name, fs::perms::owner_all);
  };
  // sbatch answers 4242, then 4243, ...
  tool("sbatch", fmt::format("n=$(cat {0}/next 2>/dev/null || echo 4242); echo $((n + 1)) > {0}/next; "
                             "echo \"Submitted batch job $n\"\n", d.string()).c_str());
  tool("sacct", "printf '4242_2|TIMEOUT\\n4242_2.batch|CANCELLED\\n4242_0|RUNNING\\n99_1|FAILED\\n'\n");
  tool("squeue", "printf '4242_0 RUNNING\\n4242_1 PENDING\\n'\n");
  const std::string old_path = std::getenv("PATH");
  setenv("PATH", (d.string() + "/bin:" + old_path).c_str(), 1);
  exp::SweepOptions o;
  o.preset = "nchain";
  o.methods = {"lesson"};
  o.seeds = {0, 1, 2};
  o.out = d / "sweep";
  o.lesson_binary = "/bin/true";
  exp::submit_slurm(o, exp::SlurmOptions{});
  const auto manifest = nlohmann::json::parse(io::read_file(o.out / "sweep.json"));
  EXPECT_EQ(manifest.at("slurm").at("jobs").at(0).at("job"), "4242");
  EXPECT_EQ(manifest.at("slurm").at("jobs").at(0).at("tasks"), (nlohmann::json{"lesson-s0", "lesson-s1", "lesson-s2"}));
  const auto s = sweep_status(o.out);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[0].slurm, "RUNNING");  // squeue's view wins over sacct's
  EXPECT_EQ(s[1].slurm, "PENDING");
  EXPECT_EQ(s[1].state, "queued");
  EXPECT_EQ(s[2].slurm, "TIMEOUT");
  EXPECT_EQ(s[2].state, "pending");
  // Resubmitted while tasks 0 and 1 are still running and queued: only seed 2 gets a task, in a
  // second job kept beside the first.
  const exp::SweepResult again = exp::submit_slurm(o, exp::SlurmOptions{});
  EXPECT_EQ(again.queued, 2);
  const auto jobs = nlohmann::json::parse(io::read_file(o.out / "sweep.json")).at("slurm").at("jobs");
  ASSERT_EQ(jobs.size(), 2u);
  EXPECT_EQ(jobs.at(1).at("job"), "4243");
  EXPECT_EQ(jobs.at(1).at("tasks"), (nlohmann::json{"lesson-s2"}));
  setenv("PATH", old_path.c_str(), 1);
  EXPECT_EQ(sweep_status(o.out)[1].slurm, "") << "no Slurm here: its states are simply unknown";
  fs::remove_all(d);
}

TEST(Sweep, SlurmArrayScriptPassesValuesLiterallyAndResumes) {
  const fs::path dir = fs::temp_directory_path() / ("lesson_slurm_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  // A stand-in for `lesson` that prints its arguments, one per line.
  const fs::path fake = dir / "fake-lesson";
  std::ofstream(fake) << "#!/bin/bash\nprintf '%s\\n' \"$@\"\n";
  fs::permissions(fake, fs::perms::owner_all);
  exp::SweepOptions o;
  o.preset = "nchain";
  o.methods = {"lesson"};
  o.seeds = {3, 4};
  o.out = dir / "sweep";
  o.steps = 1480;
  o.sets = {"run.env=nchain; touch pwned '$(x)' \"q\""};
  o.lesson_binary = fake;
  exp::SlurmOptions slurm;
  slurm.partition = "cpu";
  slurm.time = "01:00:00";
  exp::SweepResult r;
  const std::string script = exp::slurm_array_script(o, slurm, r);
  EXPECT_EQ(r.runs, 2);
  for (const char* line : {"#SBATCH --array=0-1\n", "#SBATCH --partition=cpu\n",
                           "#SBATCH --time=01:00:00\n", "#SBATCH --cpus-per-task=1\n",
                           "#SBATCH --signal=B:USR1@300\n", "#SBATCH --requeue\n"})
    EXPECT_NE(script.find(line), std::string::npos) << line << script;
  std::ofstream(dir / "s.sh") << script;
  const std::string run4 = fs::absolute(o.out / "lesson-s4").string();
  auto task = [&](int id) {
    // The task's own line goes to Slurm's log; the run's output to the run's log.
    fs::remove(run4 + ".log");
    const std::string cmd = fmt::format("cd {} && SLURM_ARRAY_TASK_ID={} bash s.sh > out.txt 2>&1",
                                        dir.string(), id);
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
    EXPECT_NE(io::read_file(dir / "out.txt").find("lesson-s4"), std::string::npos);
    std::ifstream in(run4 + ".log");
    std::vector<std::string> lines;
    for (std::string l; std::getline(in, l);) lines.push_back(l);
    return lines;
  };
  std::vector<std::string> a = task(1);  // a fresh start of seed 4, the value intact
  ASSERT_GE(a.size(), 3u);
  EXPECT_EQ(a[0], "train");
  EXPECT_NE(std::find(a.begin(), a.end(), run4), a.end());
  EXPECT_EQ(a.back(), "run.env=nchain; touch pwned '$(x)' \"q\"");
  EXPECT_FALSE(fs::exists(dir / "pwned"));
  fs::create_directories(run4);
  std::ofstream(fs::path(run4) / "config.toml") << "";  // the run exists now: the task resumes it
  EXPECT_EQ(task(1), (std::vector<std::string>{"train", "--resume", run4, "--quiet", "--steps", "1480", "--set",
                                              "run.learner_threads=1"}));
  fs::remove_all(dir);
}

// A plan file's runs, each with its own preset, method, steps and overrides; a relative
// init_from becomes absolute (a Slurm task starts in another directory); the Slurm script
// resumes each run to its own steps and is named by the plan.
TEST(Sweep, PlanFileRunsEachWithItsOwnSettings) {
  const fs::path dir = fs::temp_directory_path() / ("lesson_plan_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "source");
  std::ofstream(dir / "plan.toml") << R"(# two runs
[[run]]
name = "a"
preset = "nchain"
method = "lowest-bit"
seed = 7
steps = 300

[[run]]
name = "b.1"
preset = "point-maze"
variant = "paper"
set = ["low.batch=64", "phi.hidden=8,8"]
init_from = ")" << (dir / "source").string() << R"("
)";
  auto check_of = [](std::vector<std::string> sets, fs::path lesson, fs::path out) {
    PlanCheck c;
    c.extra_sets = std::move(sets);
    c.lesson_binary = std::move(lesson);
    c.out = std::move(out);
    return c;
  };
  const auto runs = load_plan(dir / "plan.toml", check_of({"run.threads=1"}, "", ""));
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].name, "a");
  EXPECT_EQ(runs[0].method, "lowest-bit");
  EXPECT_EQ(runs[0].seed, 7u);
  EXPECT_FALSE(runs[1].seed) << "the preset's own";
  EXPECT_EQ(runs[0].steps, 300);
  EXPECT_EQ(runs[1].method, "") << "the preset's own";
  EXPECT_EQ(runs[1].variant, "paper");
  EXPECT_EQ(runs[1].steps, 0);
  EXPECT_EQ(runs[1].sets, (std::vector<std::string>{"low.batch=64", "phi.hidden=8,8"}));
  EXPECT_EQ(runs[1].init_from, (dir / "source").string());
  // The sweep's own --set is checked with each run: an unknown key names the run.
  const std::string error = test::error_of([&] { load_plan(dir / "plan.toml", check_of({"low.nope=1"}, "", "")); });
  EXPECT_NE(error.find("plan.toml:2: run 1 (a): unknown option 'low.nope'"), std::string::npos) << error;
  // With --lesson, the executable that will train the runs resolves them (a stand-in here that
  // refuses point-maze): its error, with the run and the executable named.
  const fs::path fake = dir / "fake-lesson";
  std::ofstream(fake) << "#!/bin/bash\ncase \" $* \" in *' point-maze '*) echo \"error: unknown preset 'point-maze'\"; exit 1;; esac\n";
  fs::permissions(fake, fs::perms::owner_all);
  const std::string refused = test::error_of([&] { load_plan(dir / "plan.toml", check_of({}, fake, "")); });
  EXPECT_NE(refused.find("plan.toml:9: run 2 (b.1) (checked with " + fake.string() + "): error: unknown preset 'point-maze'"),
            std::string::npos)
      << refused;
  // Names that would clash with the sweep's own files, and a missing init_from of a run not yet started.
  for (const char* name : {"x.log", ".hidden", "sweep.json", "a/b"}) {
    std::ofstream(dir / "bad.toml") << "[[run]]\nname = \"" << name << "\"\npreset = \"nchain\"\n";
    EXPECT_NE(test::error_of([&] { load_plan(dir / "bad.toml"); }).find("'name'"), std::string::npos) << name;
  }
  std::ofstream(dir / "bad.toml") << "[[run]]\nname = \"t\"\npreset = \"nchain\"\ninit_from = \"gone\"\n";
  EXPECT_NE(test::error_of([&] { load_plan(dir / "bad.toml"); }).find("init_from 'gone' does not exist"), std::string::npos);
  fs::create_directories(dir / "sweep" / "t");
  std::ofstream(dir / "sweep" / "t" / "config.toml") << "";
  EXPECT_EQ(load_plan(dir / "bad.toml", check_of({}, "", dir / "sweep")).size(), 1u) << "a started run only resumes";

  exp::SweepOptions o;
  o.runs = runs;
  o.plan_name = "plan";
  o.out = dir / "sweep";
  o.lesson_binary = "/bin/true";
  exp::SweepResult r;
  const std::string script = exp::slurm_array_script(o, exp::SlurmOptions{}, r);
  EXPECT_EQ(r.runs, 2);
  EXPECT_NE(script.find("#SBATCH --job-name='lesson-plan'"), std::string::npos) << script;
  EXPECT_NE(script.find("'--method' 'lowest-bit' '--variant' 'reference' '--seed' '7'"), std::string::npos) << script;
  EXPECT_NE(script.find("more=('--quiet' '--steps' '300' '--set' 'run.learner_threads=1')"), std::string::npos) << script;
  EXPECT_NE(script.find("more=('--quiet' '--set' 'run.learner_threads=1')"), std::string::npos) << "run b keeps its preset's steps\n" << script;
  EXPECT_NE(script.find("'--init-from' '" + (dir / "source").string() + "'"), std::string::npos) << script;
  fs::remove_all(dir);
}

TEST(Sweep, SeedLists) {
  EXPECT_EQ(parse_seed_list("0-3"), (std::vector<unsigned long>{0, 1, 2, 3}));
  EXPECT_EQ(parse_seed_list("1,5,7-8"), (std::vector<unsigned long>{1, 5, 7, 8}));
  EXPECT_THROW(parse_seed_list("3-1"), std::exception);
  EXPECT_THROW(parse_seed_list("a"), std::exception);
}

// Two fake runs of one method and one of another: the aggregate and the PNG.
TEST(Plot, AggregatesSeedsAndWritesAPngOfTheRequestedSize) {
  const fs::path root = fs::temp_directory_path() / ("lesson_plot_test_" + std::to_string(::getpid()));
  fs::remove_all(root);
  auto make_run = [&](const std::string& name, const std::string& method, std::vector<double> hard) {
    const fs::path d = root / name;
    fs::create_directories(d);
    std::ofstream(d / "config.toml") << "[run]\nenv = \"ant-maze\"\n[low]\nalgo = \"ddpg\"\n[phi]\nmethod = \"" << method << "\"\n";
    std::ofstream f(d / "eval.csv");
    f << "episode,env_steps,hard_success,random_success,wall_time_s\n";
    for (size_t i = 0; i < hard.size(); ++i) f << (i + 1) * 50 << "," << (i + 1) * 25000 << "," << hard[i] << ",0,1\n";
  };
  make_run("lesson-s0", "lesson", {0.0, 0.2, 0.6});
  make_run("lesson-s1", "lesson", {0.2, 0.4, 0.8});
  make_run("oracle-s0", "oracle", {0.1, 0.1});
  std::vector<RunCurve> curves;
  for (const auto& r : find_runs({root})) curves.push_back(read_run_curve(r, "auto"));
  const auto groups = aggregate(curves);
  ASSERT_EQ(groups.size(), 2u);
  EXPECT_EQ(groups[0].label, "lesson");
  EXPECT_EQ(groups[0].x, (std::vector<double>{25000, 50000, 75000}));
  EXPECT_NEAR(groups[0].y[2].mean, 0.7, 1e-12);
  EXPECT_EQ(groups[0].y[2].n, 2);
  EXPECT_NEAR(groups[0].y[2].high - 0.7, 12.706 * (0.1 * std::sqrt(2.0)) / std::sqrt(2.0), 1e-9);

  PlotOptions o;
  o.out = root / "curve.png";
  o.width = 640;
  o.height = 400;
  o.csv = root / "curves.csv";
  o.title = "the code's reward scale";  // a quote inside gnuplot's quoted strings
  plot_runs({root}, o);
  const auto rows = io::read_csv(o.csv);
  ASSERT_EQ(rows.size(), 6u);  // header, lesson at 3 x, oracle at 2
  EXPECT_EQ(rows[0], (std::vector<std::string>{"label", "env_steps", "seeds", "mean", "low", "high"}));
  EXPECT_EQ(rows[3][0], "lesson");
  EXPECT_EQ(rows[3][1], "75000");
  EXPECT_EQ(rows[3][2], "2");
  EXPECT_NEAR(std::stod(rows[3][3]), 0.7, 1e-12);
  EXPECT_NEAR(std::stod(rows[3][5]), groups[0].y[2].high, 1e-12);
  EXPECT_EQ(rows[5][0], "oracle");
  EXPECT_EQ(test::png_size(o.out), std::make_pair(640, 400));  // IHDR width, height
  EXPECT_GT(fs::file_size(o.out), 5000u);  // not an empty canvas

  // Labels per directory: the two lesson seeds as two lines, the oracle under its own name.
  o.labels = {"seed 0", "seed 1", "xy"};
  plot_runs({root / "lesson-s0", root / "lesson-s1", root / "oracle-s0"}, o);
  const auto labelled = io::read_csv(o.csv);
  ASSERT_EQ(labelled.size(), 9u);  // header, 3 + 3 + 2 rows
  EXPECT_EQ(labelled[1][0], "seed 0");
  EXPECT_EQ(labelled[1][2], "1");
  EXPECT_EQ(labelled[4][0], "seed 1");
  EXPECT_NEAR(std::stod(labelled[6][3]), 0.8, 1e-12);
  EXPECT_EQ(labelled[8][0], "xy");
  o.labels = {"one"};
  EXPECT_THROW(plot_runs({root / "lesson-s0", root / "oracle-s0"}, o), std::runtime_error);

  // A log kept on its own (docs/evidence/NAME.eval.csv) is a run of its own, named by its file,
  // beside a run directory; a coverage log beside it is refused (one metric per figure).
  fs::copy_file(root / "oracle-s0" / "eval.csv", root / "oracle-kept.eval.csv");
  o.labels.clear();
  plot_runs({root / "lesson-s0", root / "oracle-kept.eval.csv"}, o);
  const auto kept = io::read_csv(o.csv);
  ASSERT_EQ(kept.size(), 6u);  // header, 3 + 2 rows
  EXPECT_EQ(kept[1][0], "lesson");
  EXPECT_EQ(kept[4][0], "oracle-kept");
  EXPECT_EQ(kept[4][1], "25000");
  EXPECT_NEAR(std::stod(kept[5][3]), 0.1, 1e-12);
  std::ofstream(root / "coverage.csv") << "episode,coverage\n0,0.25\n1,0.5\n";
  EXPECT_EQ(read_run_curve(root / "coverage.csv", "auto").metric, "coverage");
  EXPECT_EQ(read_run_curve(root / "coverage.csv", "auto").x, (std::vector<double>{1, 2}));
  EXPECT_THROW(plot_runs({root / "lesson-s0", root / "coverage.csv"}, o), std::runtime_error);
  std::ofstream(root / "empty.csv");
  EXPECT_THROW(plot_runs({root / "empty.csv"}, o), std::runtime_error);
  EXPECT_THROW(plot_runs({root / "missing.csv"}, o), std::runtime_error);
  fs::remove_all(root);
}

// A figure's --csv redraws it without its runs: the curves come back as they were written (seed
// counts, bands), beside a run's log; one --label cannot name a file of several curves.
TEST(Plot, AKeptCurvesFileIsDrawnAsItIs) {
  const fs::path root = fs::temp_directory_path() / ("lesson_plot_kept_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root);
  const std::string text =
      "label,env_steps,seeds,mean,low,high\n"
      "lesson,25000,3,0.2,-0.1,0.5\nlesson,50000,2,0.7,0.4,1\noracle,25000,1,0.1,0.1,0.1\n";
  std::ofstream(root / "fig.csv") << text;
  ASSERT_TRUE(is_curves_file(root / "fig.csv"));
  std::string x;
  const auto groups = read_curves_file(root / "fig.csv", &x);
  EXPECT_EQ(x, "env_steps");
  ASSERT_EQ(groups.size(), 2u);
  EXPECT_EQ(groups[0].x, (std::vector<double>{25000, 50000}));
  EXPECT_EQ(groups[0].y[0].n, 3);
  EXPECT_DOUBLE_EQ(groups[0].y[0].low, -0.1);

  PlotOptions o;
  o.out = root / "again.png";
  o.csv = root / "again.csv";
  plot_runs({root / "fig.csv"}, o);
  std::ifstream again(o.csv);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(again), {}), text);  // the curves unchanged
  EXPECT_GT(fs::file_size(o.out), 5000u);

  // Beside an eval.csv kept on its own: the log's curve first, the kept ones after it.
  std::ofstream(root / "nor.eval.csv") << "episode,env_steps,hard_success,random_success,wall_time_s\n"
                                       << "50,25000,0.4,0,1\n";
  plot_runs({root / "nor.eval.csv", root / "fig.csv"}, o);
  const auto mixed = io::read_csv(o.csv);
  ASSERT_EQ(mixed.size(), 5u);
  EXPECT_EQ(mixed[1][0], "nor");
  EXPECT_EQ(mixed[2][0], "lesson");
  EXPECT_EQ(mixed[2][2], "3");

  o.labels = {"a", "b"};
  EXPECT_NE(test::error_of([&] { plot_runs({root / "nor.eval.csv", root / "fig.csv"}, o); }).find("fig.csv holds 2 curves"),
            std::string::npos);
  std::ofstream(root / "one.csv") << "label,env_steps,seeds,mean,low,high\nlesson,25000,1,0.5,0.5,0.5\n";
  plot_runs({root / "nor.eval.csv", root / "one.csv"}, o);
  EXPECT_EQ(io::read_csv(o.csv)[2][0], "b");
  // A label may hold a comma in the figure, but not in the curves file, which is never quoted.
  o.labels = {"nor, seed 0", "b"};
  fs::remove(o.csv);
  EXPECT_NE(test::error_of([&] { plot_runs({root / "nor.eval.csv", root / "one.csv"}, o); })
                .find("the label 'nor, seed 0' holds a comma"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(o.csv));
  const fs::path no_csv = o.csv;
  o.csv.clear();
  fs::remove(o.out);
  plot_runs({root / "nor.eval.csv", root / "one.csv"}, o);
  EXPECT_GT(fs::file_size(o.out), 5000u);
  o.csv = no_csv;
  // A coverage figure (x in episodes) beside a success log: one metric per figure.
  o.labels.clear();
  std::ofstream(root / "cov.csv") << "label,episodes,seeds,mean,low,high\nlesson,1,20,0.3,0.2,0.4\n";
  EXPECT_THROW(plot_runs({root / "nor.eval.csv", root / "cov.csv"}, o), std::runtime_error);
  o.metric = "coverage";  // a success figure cannot be drawn as coverage, nor coverage as success
  EXPECT_NE(test::error_of([&] { plot_runs({root / "fig.csv"}, o); }).find("--metric coverage"), std::string::npos);
  o.metric = "random_success";
  EXPECT_THROW(plot_runs({root / "cov.csv"}, o), std::runtime_error);
  fs::remove_all(root);
}

// lesson summary: the counts, the window's mean, first >= threshold and the stretches, by hand.
TEST(Summary, ARunsEvaluationsGiveItsResultsRow) {
  const fs::path dir = fs::temp_directory_path() / ("lesson_summary_" + std::to_string(::getpid()));
  fs::create_directories(dir / "run");
  // 6 evaluations; hard: 0, 0.2, 0.9, 0.5, 1.0, 0.8
  std::ofstream(dir / "run" / "eval.csv")
      << "episode,env_steps,hard_success,random_success,hard_final_distance,random_final_distance,wall_time_s\n"
      << "50,25500,0,0.1,7.5,3,1\n100,50500,0.2,0.4,6,3,2\n150,75500,0.9,0.6,2,3,3\n"
      << "200,100500,0.5,0.7,3,3,4\n250,125500,1.0,0.9,1.5,3,5\n300,150000,0.8,0.8,2.5,3,6\n";
  SummaryOptions o;
  o.last = 50000;  // steps > 100000: 100500, 125500, 150000
  o.every = 50000;
  o.tail = 2;
  const EvalSummary s = summarize_eval_log(dir / "run", o);
  EXPECT_EQ(s.label, "run");
  EXPECT_EQ(s.evaluations, 6);
  EXPECT_EQ(s.last_step, 150000);
  EXPECT_EQ(s.above_zero, 5);
  EXPECT_DOUBLE_EQ(s.best, 1.0);
  EXPECT_EQ(s.best_step, 125500);
  ASSERT_TRUE(s.first_at_threshold.has_value());
  EXPECT_EQ(*s.first_at_threshold, 75500);
  EXPECT_EQ(s.window_from, 100001);
  EXPECT_EQ(s.window_evaluations, 3);
  EXPECT_NEAR(s.window_mean, (0.5 + 1.0 + 0.8) / 3, 1e-12);
  ASSERT_EQ(s.stretches.size(), 3u);  // (0, 50k]: 0; (50k, 100k]: 0.2, 0.9; (100k, 150k]: 0.5, 1.0, 0.8
  EXPECT_NEAR(s.stretches[0].mean, 0.0, 1e-12);
  EXPECT_EQ(s.stretches[1].evaluations, 2);
  EXPECT_NEAR(s.stretches[1].mean, 0.55, 1e-12);
  EXPECT_NEAR(s.stretches[2].mean, 2.3 / 3, 1e-12);
  EXPECT_DOUBLE_EQ(s.tail_random_min, 0.8);
  EXPECT_DOUBLE_EQ(s.tail_random_max, 0.9);
  EXPECT_DOUBLE_EQ(s.tail_distance_min, 1.5);
  EXPECT_DOUBLE_EQ(s.tail_distance_max, 2.5);

  o.from = 50000;  // an explicit window, inclusive: 50500 and 75500
  o.to = 75500;
  o.threshold = 1.0;
  const EvalSummary w = summarize_eval_log(dir / "run" / "eval.csv", o);
  EXPECT_EQ(w.label, "eval");
  EXPECT_EQ(w.window_evaluations, 2);
  EXPECT_NEAR(w.window_mean, 0.55, 1e-12);
  EXPECT_EQ(*w.first_at_threshold, 125500);
  SummaryOptions last50k;
  last50k.last = 50000;
  const std::string md = summary_markdown({s}, last50k);
  EXPECT_NE(md.find("| run | 6 to 150k | 5 | 1.0 (125.5k) | 0.77 (3 evaluations, 100k-150k) |"), std::string::npos)
      << md;  // --last's window (100k, 150k] is named by its open end, not "100.001k"
  EXPECT_NE(summary_markdown({w}, o).find("0.55 (2 evaluations, 50k-75.5k)"), std::string::npos);
  EXPECT_NE(md.find("| 75.5k |"), std::string::npos) << md;
  SummaryOptions until;  // the log read to 100500: 4 evaluations, the last 2 the tail
  until.until = 100500;
  until.tail = 2;
  until.last = 50000;
  const EvalSummary u = summarize_eval_log(dir / "run", until);
  EXPECT_EQ(u.evaluations, 4);
  EXPECT_EQ(u.last_step, 100500);
  EXPECT_EQ(u.above_zero, 3);
  EXPECT_DOUBLE_EQ(u.best, 0.9);
  EXPECT_EQ(u.window_evaluations, 2);  // (50500, 100500]: 75500, 100500
  EXPECT_NEAR(u.window_mean, 0.7, 1e-12);
  EXPECT_DOUBLE_EQ(u.tail_random_min, 0.6);
  EXPECT_DOUBLE_EQ(u.tail_distance_max, 3);
  until.until = 25000;
  EXPECT_NE(test::error_of([&] { summarize_eval_log(dir / "run", until); }).find("no evaluation at or before --until 25000 (its first is at 25500)"),
            std::string::npos);
  EXPECT_EQ(format_steps(1825500), "1.8255M");
  EXPECT_EQ(format_steps(1500000), "1.5M");
  EXPECT_EQ(format_steps(950), "950");
  EXPECT_NE(test::error_of([&] { summarize_eval_log(dir / "none", o); }).find("none is neither a run directory"),
            std::string::npos);
  fs::create_directories(dir / "fresh");
  EXPECT_NE(test::error_of([&] { summarize_eval_log(dir / "fresh", o); }).find("fresh/eval.csv does not exist"),
            std::string::npos);
  std::ofstream(dir / "bad.eval.csv") << "episode,env_steps\n50,25500\n";
  EXPECT_NE(test::error_of([&] { summarize_eval_log(dir / "bad.eval.csv", o); }).find("hard_success"),
            std::string::npos);
  fs::remove_all(dir);
}

// lesson stability --csv, read back: the curves in file order, NaN kept; rows of one label split
// by another's are refused.
TEST(Stability, AKeptCsvReadsBackItsCurves) {
  const fs::path dir = fs::temp_directory_path() / ("lesson_stability_kept_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::vector<StabilityCurve> curves{{"hess", {{25500, NAN, 0.5, NAN}, {50500, 2.0, 4.0, 0.5}}},
                                     {"lesson", {{25500, NAN, 1.0, NAN}}}};
  io::write_file_atomic(dir / "s.csv", stability_csv(curves));
  const auto back = read_stability_csv(dir / "s.csv");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].label, "hess");
  ASSERT_EQ(back[0].rows.size(), 2u);
  EXPECT_EQ(back[0].rows[1].env_steps, 50500);
  EXPECT_DOUBLE_EQ(back[0].rows[1].relative, 0.5);
  EXPECT_TRUE(std::isnan(back[0].rows[0].change));
  EXPECT_EQ(back[1].label, "lesson");
  EXPECT_EQ(stability_csv(back), stability_csv(curves));
  std::ofstream(dir / "split.csv") << "label,env_steps,change,spread,relative\na,1,1,1,1\nb,1,1,1,1\na,2,1,1,1\n";
  EXPECT_THROW(read_stability_csv(dir / "split.csv"), std::runtime_error);
  std::ofstream(dir / "other.csv") << "label,env_steps,seeds,mean,low,high\n";
  EXPECT_THROW(read_stability_csv(dir / "other.csv"), std::runtime_error);
  fs::remove_all(dir);
}


TEST(Slowness, MetricOnAHandBuiltPhi) {
  // phi(s) = (s[0], s[2]); two transitions moving phi by (3, 4) and by (0, 1): mean (5 + 1) / 2.
  const subgoal::FixedFeatures phi("hand", 3, {0, 2});
  const std::vector<std::pair<std::vector<float>, std::vector<float>>> pairs = {
      {{0, 9, 0}, {3, -9, 4}}, {{1, 1, 1}, {1, 5, 2}}};
  EXPECT_DOUBLE_EQ(mean_slowness(phi, pairs), 3.0);
  // Another selection sees only what its coordinate does.
  const subgoal::FixedFeatures middle("middle", 3, {1});
  EXPECT_DOUBLE_EQ(mean_slowness(middle, pairs), (18.0 + 4.0) / 2);
}

// What phi follows, on a run whose subgoal space is the oracle (x, y) = (s[0], s[1]) of the
// Point: position explains all of it, and the best single coordinates are x and y; the
// heading s[2], turned at random, explains almost none. And the scale-free slowness of the
// oracle row equals the oracle space's own (the same x, y through the observation).
TEST(Slowness, PhiDependenceAndRelativeSlownessOnTheOracle) {
  PresetRequest r;
  r.preset = "point-maze";
  r.steps = 1000;
  r.sets = {"phi.method=oracle", "env.max_episode_steps=100", "low.actor_hidden=16",
            "low.critic_hidden=16", "high.hidden=16", "low.updates_per_episode=2"};
  hrl::Trainer t(resolve_config(r));
  for (int e = 0; e < 10; ++e) t.train_episode();
  const auto rows = phi_dependence(t, 2000, 3);
  ASSERT_EQ(rows[0].feature, "position (x, y)");
  EXPECT_GT(rows[0].r2, 0.9999);
  EXPECT_TRUE(rows[1].feature == "s[0]" || rows[1].feature == "s[1]") << rows[1].feature;
  for (const auto& row : rows)
    if (row.feature == "s[2]") {
      EXPECT_LT(row.r2, 0.2);
    }
  const auto table = slowness_table(t, 200, 2, 4);
  ASSERT_EQ(table.front().representation, "oracle");
  ASSERT_EQ(table.back().representation, "oracle (x, y)");
  EXPECT_NEAR(table.front().relative, table.back().relative, 1e-4);
  EXPECT_GT(table.front().relative, 0.0);
}

// Table 1 measures another run's representation on this run's transitions: an oracle run
// compared with a LESSON run of the Point gets the row of the true (x, y), the same transitions.
// A run of another env, or one with no representation, is refused before any rollout, by name.
TEST(Slowness, ComparedRunIsMeasuredOnTheSameTransitions) {
  PresetRequest r;
  r.preset = "point-maze";
  r.steps = 1000;
  r.sets = {"env.max_episode_steps=100", "low.actor_hidden=16", "low.critic_hidden=16", "high.hidden=16"};
  hrl::Trainer lesson_run(resolve_config(r));
  r.sets.push_back("phi.method=oracle");
  hrl::Trainer oracle_run(resolve_config(r));
  const auto table = slowness_table(lesson_run, 150, 2, 4, {{"runs/oracle", &oracle_run}});
  ASSERT_EQ(table[0].representation, "lesson");
  ASSERT_EQ(table[1].representation, "oracle");
  EXPECT_EQ(table[1].detail, "runs/oracle at 0 env steps");
  ASSERT_EQ(table.back().representation, "oracle (x, y)");
  EXPECT_NEAR(table[1].slowness, table.back().slowness, 1e-5);
  EXPECT_GT(table[1].slowness, 0.0);
  EXPECT_NEAR(table[1].relative, table.back().relative, 1e-4);

  PresetRequest chain;
  chain.preset = "nchain";
  hrl::Trainer nchain_run(resolve_config(chain));
  auto e = test::error_of([&] { slowness_table(lesson_run, 10, 1, 0, {{"runs/chain", &nchain_run}}); });
  EXPECT_NE(e.find("compared run runs/chain is of env 'nchain'"), std::string::npos) << e;
  r.sets = {"flat.hidden=16,16"};
  r.method = "sac";
  auto flat = make_agent(resolve_config(r));
  e = test::error_of([&] { slowness_table(lesson_run, 10, 1, 0, {{"runs/flat", flat.get()}}); });
  EXPECT_NE(e.find("compared run runs/flat (method 'sac' at 0 env steps) has no learned representation"),
            std::string::npos)
      << e;
}

// One writer per run directory: a second lock on the same directory is refused, naming the
// process that holds it; the lock goes with its holder.
TEST(Guard, RunLockRefusesASecondWriterNamingTheHolder) {
  const fs::path dir = fs::temp_directory_path() / "lesson_lock_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    RunLock first(RunFiles{dir}.lock());
    const std::string e = test::error_of([&] { RunLock second(RunFiles{dir}.lock()); });
    EXPECT_NE(e.find("in use: process " + std::to_string(getpid())), std::string::npos) << e;
    EXPECT_NE(e.find("train.lock"), std::string::npos) << e;
  }
  EXPECT_EQ(test::error_of([&] { RunLock again(RunFiles{dir}.lock()); }), "");
  fs::remove_all(dir);
}

// A non-finite loss stops the run naming the network; NaN where no update ran is no error.
TEST(Guard, NonFiniteLossNamesTheNetwork) {
  hrl::EpisodeStats s(std::make_shared<const io::LogColumns>(hrl::shared_log_columns()));
  s.episode = 7;
  s.env_steps = 4000;
  EXPECT_EQ(test::error_of([&] { check_finite(s); }), "");  // no updates: NaN means "none"
  s.set("low_updates", 200);
  s.set("low_actor_loss", 1.5);
  s.set("low_critic_loss", std::numeric_limits<double>::infinity());
  const std::string e = test::error_of([&] { check_finite(s); });
  EXPECT_NE(e.find("low-level critic loss became inf in episode 7 (env step 4000"), std::string::npos) << e;
}

// A checkpoint never holds NaN: saving refuses it and names the entry, and the archive being
// written is left without it.
TEST(Guard, SavingRefusesNonFiniteStateNamingTheEntry) {
  io::Archive ar;
  rl::StateIo io = rl::StateIo::saving(ar).scope("low");
  std::vector<float> good{1.f, 2.f}, bad{1.f, std::nanf(""), 3.f, std::nanf("")};
  io.floats("fine", good.data(), good.size());
  const std::string e = test::error_of([&] { io.floats("critic", bad.data(), bad.size()); });
  EXPECT_NE(e.find("2 of the 4 values of 'low.critic' are not finite"), std::string::npos) << e;
  EXPECT_TRUE(ar.has("low.fine"));
  EXPECT_FALSE(ar.has("low.critic"));
}

// A stop signal is noted, not acted on at once: the run checks it at its next episode end.
TEST(Guard, FirstSignalIsRecordedForAGracefulStop) {
  {
    StopSignals signals;
    EXPECT_EQ(StopSignals::received(), 0);
    kill(getpid(), SIGUSR1);  // process-directed, as kill(1) and Slurm send it
    for (int i = 0; i < 400 && StopSignals::received() == 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    EXPECT_EQ(StopSignals::received(), SIGUSR1);
    EXPECT_EQ(signal_name(SIGUSR1), "SIGUSR1");
  }
  StopSignals::clear();
}

// timeout(1) sends SIGTERM to the run and then to its group: the repeat within the grace period
// is the same request, not the "second signal" that ends the process (this test would die).
TEST(Guard, TheSameSignalAgainAtOnceIsOneRequest) {
  {
    StopSignals signals;
    kill(getpid(), SIGTERM);
    for (int i = 0; i < 400 && StopSignals::received() == 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    kill(getpid(), SIGTERM);
    kill(getpid(), SIGTERM);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_EQ(StopSignals::received(), SIGTERM);
  }
  StopSignals::clear();
}

// A checkpoint's generator state is checked at load: all-zero xoshiro words would make every
// draw 0 and normal() loop for ever (a crafted checkpoint hung `lesson train` at 100% CPU).
TEST(Guard, LoadingRefusesAnImpossibleGeneratorState) {
  io::Archive ar;
  Rng good(3);
  rl::StateIo::saving(ar).rng("rng.explore", good);
  Rng loaded;
  EXPECT_EQ(test::error_of([&] { rl::StateIo::loading(ar).rng("rng.explore", loaded); }), "");
  EXPECT_TRUE(loaded == good);
  const uint64_t zero[6] = {};
  ar.put_u64s("rng.explore", zero, 6);
  std::string e = test::error_of([&] { rl::StateIo::loading(ar).rng("rng.explore", loaded); });
  EXPECT_NE(e.find("'rng.explore'"), std::string::npos) << e;
  EXPECT_NE(e.find("all four xoshiro words are zero"), std::string::npos) << e;
  const uint64_t bad_flag[6] = {1, 2, 3, 4, 7, 0};
  ar.put_u64s("rng.explore", bad_flag, 6);
  e = test::error_of([&] { rl::StateIo::loading(ar).rng("rng.explore", loaded); });
  EXPECT_NE(e.find("spare-normal flag"), std::string::npos) << e;
  EXPECT_FALSE(Rng::valid({{0, 0, 0, 0}, false, 0.0}));
  EXPECT_FALSE(Rng::valid({{1, 0, 0, 0}, true, std::nan("")}));
  EXPECT_TRUE(Rng::valid({{0, 0, 0, 1}, false, std::nan("")}));  // no spare kept: its value is unused
}

// The memory estimate, by hand for flat SAC with one hidden layer of 10 on Point Maze (s = 6
// with the default heading, G = 2, a = 2): policy 8-10-4, two Q networks and their targets 10-10-1,
// 16 bytes a trained parameter (weights, gradient, two Adam moments), 4 a target's; the replay
// holds 100 transitions of 2 (s + G) + a + 2 = 20 floats.
TEST(Memory, EstimateByHandAndRefusalNamesTheLargestPart) {
  hrl::TrainConfig c;
  c.run.env = "point-maze";
  c.phi.method = "sac";
  c.section<baselines::FlatConfig>().sac.hidden = {10};
  c.section<baselines::FlatConfig>().buffer_size = 100;
  const auto env = envs::make_env(c.run.env, c.env);
  const envs::EnvSpec& spec = env->spec();
  ASSERT_EQ(spec.observation.dim(), 6u);
  ASSERT_EQ(spec.desired_goal.dim(), 2u);
  ASSERT_EQ(spec.action.dim(), 2u);
  const MemoryEstimate e = estimate_memory(c, spec);
  const double policy = (8 * 10 + 10) + (10 * 4 + 4), q = (10 * 10 + 10) + (10 * 1 + 1);
  EXPECT_DOUBLE_EQ(e.total(), policy * 16 + 2 * q * 4 + 2 * q * 16 + 100 * 20 * 4);
  EXPECT_NO_THROW(check_memory(c, spec, 1e9));
  c.section<baselines::FlatConfig>().sac.hidden = {65536, 65536};
  const std::string msg = test::error_of([&] { check_memory(c, spec, 24e9); });
  EXPECT_NE(msg.find("flat.hidden"), std::string::npos) << msg;
  EXPECT_NE(msg.find("24.0 GB is available"), std::string::npos) << msg;
  // Every preset's own configuration fits a 2 GB machine.
  for (const std::string& preset : preset_names()) {
    PresetRequest request;
    request.preset = preset;
    hrl::TrainConfig p = resolve_config(request);
    EXPECT_LT(estimate_memory(p, envs::make_env(p.run.env, p.env)->spec()).total(), 2e9) << preset;
  }
}

bool blocks(int sig) {
  sigset_t now;
  pthread_sigmask(SIG_BLOCK, nullptr, &now);
  return sigismember(&now, sig) == 1;
}

// The stop signals never interrupt the threads that compute (oneDNN's kernels move rsp into
// the heap: a signal frame there corrupts it): the installing thread and the threads it starts
// block them while StopSignals lives, and the mask is as before afterwards.
TEST(Guard, ComputingThreadsBlockTheStopSignalsWhileInstalled) {
  ASSERT_FALSE(blocks(SIGTERM));
  {
    StopSignals signals;
    EXPECT_TRUE(blocks(SIGTERM));
    EXPECT_TRUE(blocks(SIGUSR1));
    bool worker_blocks = false;
    std::thread([&] { worker_blocks = blocks(SIGTERM); }).join();
    EXPECT_TRUE(worker_blocks);
    struct sigaction hup {};
    sigaction(SIGHUP, nullptr, &hup);
    if (hup.sa_handler != SIG_IGN) {
      EXPECT_TRUE(blocks(SIGHUP));  // a closed terminal stops it too (not under nohup)
    }
    EXPECT_FALSE(blocks(SIGQUIT));  // others are untouched
  }
  EXPECT_FALSE(blocks(SIGTERM));
  EXPECT_FALSE(blocks(SIGUSR1));
  EXPECT_EQ(StopSignals::received(), 0);
}

// The failure itself: stop signals arriving while this thread trains (the Ant Maze preset's
// networks and updates). Before the signals had a thread of their own, a signal frame pushed
// where a oneDNN kernel had pointed rsp corrupted the heap, and a later free aborted.
TEST(Guard, SignalsDuringTrainingLeaveTheHeapIntact) {
  PresetRequest r;
  r.preset = "ant-maze";
  r.steps = 100000;
  r.sets = {"env.max_episode_steps=100", "run.learner_threads=1"};
  hrl::Trainer t(resolve_config(r));
  t.train_episode(/*collect_only=*/true);
  StopSignals signals;
  std::atomic<bool> done{false};
  std::atomic<int> sent{0};
  std::atomic<bool> unnoted{false};  // a signal sent and not yet seen
  std::thread sender([&] {
    while (!done.load()) {
      kill(getpid(), SIGUSR1);
      ++sent;
      unnoted = true;
      while (StopSignals::received() == 0 && !done.load()) std::this_thread::yield();
      if (StopSignals::received() != 0) {
        StopSignals::clear();  // each one is a first signal again
        unnoted = false;
      }
      std::this_thread::sleep_for(std::chrono::microseconds(300));
    }
  });
  for (int e = 0; e < 6; ++e) t.train_episode();
  done = true;
  sender.join();
  // A last signal may still be on its way: let the listener take it before it stops.
  for (int i = 0; i < 400 && unnoted.load() && StopSignals::received() == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  StopSignals::clear();
  EXPECT_GT(sent.load(), 50);
  EXPECT_GT(t.env_steps(), 600);
}

// Keys added after a run was made: a config of an older format may lack exactly those (they take
// their defaults); any other missing key is named. A file without config_format counts as format 1.
TEST(RunConfig, OlderFormatsMayLackOnlyTheKeysAddedSince) {
  const std::vector<std::string> all = {"run.env", "hess.a", "hess.b"};
  const std::set<std::string> given = {"run.env"};
  const std::vector<AddedKey> added = {{2, "hess.a"}, {3, "hess.b"}};
  EXPECT_TRUE(missing_config_keys(all, given, 1, added).empty());
  EXPECT_TRUE(missing_config_keys(all, given, 0, added).empty());
  EXPECT_EQ(missing_config_keys(all, given, 2, added), (std::vector<std::string>{"hess.a"}));
  EXPECT_EQ(missing_config_keys(all, given, 3, added), (std::vector<std::string>{"hess.a", "hess.b"}));
  EXPECT_EQ(missing_config_keys(all, {}, 1, added), (std::vector<std::string>{"run.env"}));
}

}  // namespace
}  // namespace lesson::exp
