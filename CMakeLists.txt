cmake_minimum_required(VERSION 3.25)
project(lesson VERSION 0.9.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# The command-line tool lands at build/lesson.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

find_package(mujoco REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(Torch REQUIRED)
find_package(Protobuf REQUIRED)
# oneDNN's own CMake config insists on OpenCL; its library and header are all we need.
find_library(DNNL_LIBRARY NAMES dnnl REQUIRED)
find_path(DNNL_INCLUDE_DIR oneapi/dnnl/dnnl.h REQUIRED)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# The static libraries also go into the Python module, so they are position-independent code.
# Debian's GCC builds PIE executables anyway; -fno-semantic-interposition keeps the calls inside
# a library as inlinable as they are in PIE code.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
add_compile_options(-fno-semantic-interposition)

# Plain C++ only: no x86 per-CPU clones or intrinsics (util/simd.h). On by itself off x86; CI
# also builds and runs the unit tests with it on, so the fallback keeps working.
option(LESSON_PORTABLE "build without x86 target clones and intrinsics" OFF)
if(NOT CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|i.86")
  set(LESSON_PORTABLE ON CACHE BOOL "" FORCE)
endif()
add_compile_definitions(LESSON_PORTABLE=$<BOOL:${LESSON_PORTABLE}>)

# ---- environments (no torch dependency) -----------------------------------------------------
add_library(lesson_envs STATIC
  src/lesson/envs/goal_env.cc
  src/lesson/envs/nchain.cc
  src/lesson/envs/registry.cc
  src/lesson/envs/maze/layout.cc
  src/lesson/envs/maze/mjcf.cc
  src/lesson/envs/maze/ant.cc
  src/lesson/envs/maze/point.cc
  src/lesson/envs/maze/top_down.cc
  src/lesson/envs/maze/maze_env.cc
  src/lesson/envs/vector_env.cc
  src/lesson/util/options.cc
  src/lesson/util/method_section.cc
)
target_include_directories(lesson_envs PUBLIC src)
target_link_libraries(lesson_envs PUBLIC mujoco::mujoco fmt::fmt lesson_concurrency)

# ---- headless pictures of the mazes (MuJoCo's renderer on OSMesa): `lesson viz --video` -------
find_library(OSMESA_LIBRARY OSMesa REQUIRED)
find_path(OSMESA_INCLUDE_DIR GL/osmesa.h REQUIRED)
add_library(lesson_render STATIC src/lesson/envs/maze/render.cc)
target_include_directories(lesson_render PUBLIC src PRIVATE ${OSMESA_INCLUDE_DIR})
target_link_libraries(lesson_render PUBLIC lesson_envs ${OSMESA_LIBRARY})

# ---- thread primitives: the worker thread, signals, the task graph ----------------------------
add_library(lesson_concurrency STATIC src/lesson/concurrency/worker.cc src/lesson/concurrency/machine.cc)
target_include_directories(lesson_concurrency PUBLIC src)
find_package(Threads REQUIRED)
target_link_libraries(lesson_concurrency PUBLIC Threads::Threads ${CMAKE_DL_LIBS})

# ---- io: checkpoint archives, atomic files, CSV logs, TOML configs, the progress line ---------
add_library(lesson_io STATIC
  src/lesson/io/atomic_file.cc
  src/lesson/io/archive.cc
  src/lesson/io/csv.cc
  src/lesson/io/toml_config.cc
  src/lesson/io/progress.cc
  src/lesson/io/record.cc
)
target_include_directories(lesson_io PUBLIC src)
target_link_libraries(lesson_io PUBLIC fmt::fmt tomlplusplus::tomlplusplus)

# ---- learners, subgoal spaces, the hierarchical agent (LibTorch) --------------------------------
add_library(lesson_agent STATIC
  src/lesson/rl/params.cc
  src/lesson/rl/adam.cc
  src/lesson/rl/mlp.cc
  src/lesson/rl/fast/kernels.cc
  src/lesson/rl/fast/onednn_linear.cc
  src/lesson/rl/fast/raw_mlp.cc
  src/lesson/rl/fast/sac_raw.cc
  src/lesson/rl/fast/ddpg_raw.cc
  src/lesson/rl/sac.cc
  src/lesson/rl/td3.cc
  src/lesson/rl/ddpg.cc
  src/lesson/rl/dqn.cc
  src/lesson/rl/replay.cc
  src/lesson/rl/state.cc
  src/lesson/subgoal/fixed_features.cc
  src/lesson/subgoal/hess.cc
  src/lesson/subgoal/hess_explore.cc
  src/lesson/subgoal/hess_phi.cc
  src/lesson/subgoal/random_bit.cc
  src/lesson/subgoal/slowness.cc
  src/lesson/subgoal/slowness_raw.cc
  src/lesson/hrl/agent.cc
  src/lesson/hrl/config.cc
  src/lesson/hrl/methods.cc
  src/lesson/hrl/low_level.cc
  src/lesson/hrl/high_level.cc
  src/lesson/hrl/schedule.cc
  src/lesson/hrl/trainer.cc
  src/lesson/baselines/emi.cc
  src/lesson/baselines/nor_repr.cc
  src/lesson/baselines/nor.cc
  src/lesson/baselines/flat_sac.cc
  src/lesson/baselines/dco_eigenfunction.cc
  src/lesson/baselines/dco.cc
  src/lesson/baselines/dco_config.cc
  src/lesson/baselines/emi_config.cc
  src/lesson/baselines/flat_sac_config.cc
  src/lesson/baselines/nor_config.cc
)
target_include_directories(lesson_agent PUBLIC src)
# The learners' hot loops: vectorise (sqrt without errno), IEEE arithmetic otherwise.
set_source_files_properties(src/lesson/rl/adam.cc src/lesson/rl/params.cc
  src/lesson/rl/fast/kernels.cc src/lesson/rl/fast/onednn_linear.cc src/lesson/rl/fast/raw_mlp.cc
  PROPERTIES COMPILE_OPTIONS "-O3;-fno-math-errno")
target_link_libraries(lesson_agent PUBLIC lesson_envs lesson_io lesson_concurrency ${TORCH_LIBRARIES} ${DNNL_LIBRARY})

# ---- TensorBoard event files (protobuf) ---------------------------------------------------------
protobuf_generate_cpp(TB_PROTO_SRCS TB_PROTO_HDRS src/lesson/io/tensorboard.proto)
add_library(lesson_tensorboard STATIC src/lesson/io/event_writer.cc ${TB_PROTO_SRCS})
target_include_directories(lesson_tensorboard PUBLIC src PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(lesson_tensorboard PUBLIC lesson_io protobuf::libprotobuf)

# ---- a run on disk: presets, run directory, resume ------------------------------------------------
# The presets are built in (cmake/embed_presets.cmake): a copied binary keeps its own.
file(GLOB LESSON_PRESETS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/configs/*.toml)
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/generated/presets.cc
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR}/configs -DOUT=${CMAKE_CURRENT_BINARY_DIR}/generated/presets.cc
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_presets.cmake
  DEPENDS ${LESSON_PRESETS} ${CMAKE_SOURCE_DIR}/cmake/embed_presets.cmake
  COMMENT "Building in the presets of configs/")
# The version and commit, regenerated at every build (cmake/version.cmake).
add_custom_target(lesson_version_source
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/generated/version.cc
          -DVERSION=${PROJECT_VERSION} -P ${CMAKE_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/generated/version.cc
  COMMENT "Recording the commit")
add_library(lesson_version STATIC ${CMAKE_CURRENT_BINARY_DIR}/generated/version.cc)
target_include_directories(lesson_version PUBLIC ${CMAKE_SOURCE_DIR}/src)
add_dependencies(lesson_version lesson_version_source)
add_library(lesson_run STATIC src/lesson/exp/run.cc src/lesson/exp/run_log.cc src/lesson/exp/run_config.cc src/lesson/exp/run_dir.cc src/lesson/exp/guard.cc src/lesson/exp/plot.cc src/lesson/exp/sweep.cc src/lesson/exp/sweep_plan_file.cc src/lesson/exp/sweep_slurm.cc src/lesson/exp/sweep_status.cc
  src/lesson/exp/analysis.cc src/lesson/exp/eval_summary.cc src/lesson/exp/bench.cc src/lesson/exp/env_rollout.cc src/lesson/exp/swap.cc src/lesson/exp/viz.cc src/lesson/exp/memory.cc src/lesson/exp/methods.cc src/lesson/exp/process.cc
  ${CMAKE_CURRENT_BINARY_DIR}/generated/presets.cc)
target_link_libraries(lesson_run PUBLIC lesson_agent lesson_tensorboard lesson_version nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})

# Rollout videos: kept out of lesson_run so that the unit tests (and their sanitizer builds)
# do not load OSMesa.
add_library(lesson_video STATIC src/lesson/exp/video.cc)
target_link_libraries(lesson_video PUBLIC lesson_run lesson_render)

# ---- command-line tool ------------------------------------------------------------------------
add_executable(lesson apps/lesson.cc apps/env_commands.cc apps/train_commands.cc apps/bench_train.cc apps/experiment_commands.cc)
target_link_libraries(lesson PRIVATE lesson_run lesson_video CLI11::CLI11 nlohmann_json::nlohmann_json)

# ---- tests ------------------------------------------------------------------------------------
enable_testing()
add_executable(lesson_tests
  tests/rng_test.cc
  tests/options_test.cc
  tests/nchain_test.cc
  tests/layout_test.cc
  tests/maze_env_test.cc
  tests/top_down_test.cc
  tests/physics_test.cc
  tests/vector_env_test.cc
)
target_link_libraries(lesson_tests PRIVATE lesson_envs GTest::gtest_main)
include(GoogleTest)
gtest_discover_tests(lesson_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS fast TIMEOUT 60)
add_executable(lesson_concurrency_tests tests/concurrency_test.cc)
target_link_libraries(lesson_concurrency_tests PRIVATE lesson_concurrency GTest::gtest_main)
gtest_discover_tests(lesson_concurrency_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS fast TIMEOUT 60)
add_executable(lesson_io_tests tests/io_test.cc tests/fuzz_io_test.cc)
target_link_libraries(lesson_io_tests PRIVATE lesson_io lesson_tensorboard GTest::gtest_main)
target_compile_definitions(lesson_io_tests PRIVATE LESSON_SOURCE_CONFIGS="${CMAKE_SOURCE_DIR}/configs")
gtest_discover_tests(lesson_io_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS fast TIMEOUT 60)
add_executable(lesson_agent_tests tests/learners_test.cc tests/fast_path_test.cc tests/replay_test.cc tests/trainer_test.cc
  tests/experiment_test.cc tests/fuzz_agent_test.cc tests/flat_sac_test.cc tests/emi_test.cc
  tests/nor_test.cc tests/dco_test.cc tests/hess_test.cc tests/hess_method_test.cc tests/agent_main.cc)
target_link_libraries(lesson_agent_tests PRIVATE lesson_run GTest::gtest)
target_compile_definitions(lesson_agent_tests PRIVATE LESSON_SOURCE_CONFIGS="${CMAKE_SOURCE_DIR}/configs")
# tests/agent_main.cc sets one math thread, as `lesson train` does, so OpenMP's spinning pool does
# not fight a loaded machine: all of them took 159 s, the longest 19 s, beside two training runs.
# 600 s leaves room for a sanitizer build on a loaded machine.
gtest_discover_tests(lesson_agent_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS agent TIMEOUT 600)
add_executable(lesson_render_tests tests/render_test.cc)
target_link_libraries(lesson_render_tests PRIVATE lesson_render GTest::gtest_main)
gtest_discover_tests(lesson_render_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS render TIMEOUT 120)
add_test(NAME cli_smoke COMMAND ${CMAKE_SOURCE_DIR}/tests/cli_smoke.sh $<TARGET_FILE:lesson>)
add_test(NAME layer_order COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/layer_order.py ${CMAKE_SOURCE_DIR})
add_test(NAME doc_links COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/doc_links.py ${CMAKE_SOURCE_DIR})
add_test(NAME layer_order_catches_planted_includes COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/layer_order.py --self-test ${CMAKE_SOURCE_DIR})
# Labels: fast (no LibTorch, seconds in all: `ctest -L fast`), agent (learners and trainer; each
# test process loads LibTorch), cli (the tool end to end), render (OSMesa pictures: outside the
# sanitizer runs, whose leak checker would report Mesa's own allocations). Timeouts per test.
# scripts/keep-evidence (the evidence logs kept at every stop).
add_test(NAME keep_evidence COMMAND ${CMAKE_SOURCE_DIR}/tests/keep_evidence.sh)
set_tests_properties(layer_order layer_order_catches_planted_includes doc_links keep_evidence PROPERTIES LABELS fast TIMEOUT 60)
add_test(NAME stop_resume COMMAND ${CMAKE_SOURCE_DIR}/tests/stop_resume.sh $<TARGET_FILE:lesson>)
# kill -9 soak, short form (the long form: tests/kill_soak.py build/lesson --kills 60 --steps 150000).
add_test(NAME kill_soak COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/kill_soak.py $<TARGET_FILE:lesson> --kills 6)
# The hostile-user probes (issue 31): links, deep configs, crafted checkpoints, signals, bad input.
add_test(NAME hostile COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/hostile.py $<TARGET_FILE:lesson>)
# Every curve figure of docs/results.md, redrawn from docs/evidence (scripts/figures).
add_test(NAME figures COMMAND ${CMAKE_SOURCE_DIR}/tests/figures.sh $<TARGET_FILE:lesson>)
set_tests_properties(cli_smoke stop_resume kill_soak hostile figures PROPERTIES LABELS cli TIMEOUT 600)

# ---- Python bindings: `import lesson` with PYTHONPATH=build/python (python/, README "Python") ----
# Debian's interpreter: its numpy and pytest are the ones scripts/setup installs.
option(LESSON_PYTHON "build the Python package (pybind11)" ON)
if(LESSON_PYTHON)
  find_program(LESSON_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
  set(Python_EXECUTABLE ${LESSON_PYTHON3})
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(lesson_python python/src/bindings.cc)
  set_target_properties(lesson_python PROPERTIES OUTPUT_NAME _core
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/lesson)
  target_link_libraries(lesson_python PRIVATE lesson_run lesson_render)
  file(GLOB LESSON_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/python/lesson/*.py)
  set(LESSON_PY_COPIES)
  foreach(f ${LESSON_PY_SOURCES})
    get_filename_component(n ${f} NAME)
    add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/python/lesson/${n}
      COMMAND ${CMAKE_COMMAND} -E copy ${f} ${CMAKE_BINARY_DIR}/python/lesson/${n} DEPENDS ${f})
    list(APPEND LESSON_PY_COPIES ${CMAKE_BINARY_DIR}/python/lesson/${n})
  endforeach()
  add_custom_target(lesson_python_files ALL DEPENDS ${LESSON_PY_COPIES})
  add_dependencies(lesson_python lesson_python_files)
  add_test(NAME python COMMAND ${LESSON_PYTHON3} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/python/tests)
  set_tests_properties(python PROPERTIES LABELS cli TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;LESSON_BIN=$<TARGET_FILE:lesson>")
  # The same tests against the package pip installs into a venv (python/pyproject.toml).
  add_test(NAME python_venv COMMAND ${CMAKE_SOURCE_DIR}/tests/python_venv.sh ${CMAKE_SOURCE_DIR}
           ${CMAKE_BINARY_DIR} $<TARGET_FILE:lesson>)
  set_tests_properties(python_venv PROPERTIES LABELS cli TIMEOUT 900 RUN_SERIAL TRUE)
endif()

# ---- benchmarks -------------------------------------------------------------------------------
add_executable(lesson_bench bench/env_bench.cc)
target_link_libraries(lesson_bench PRIVATE lesson_envs benchmark::benchmark)
add_executable(lesson_agent_bench bench/agent_bench.cc)
target_link_libraries(lesson_agent_bench PRIVATE lesson_run benchmark::benchmark)
