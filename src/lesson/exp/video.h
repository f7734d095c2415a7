// `lesson viz RUN --video out.mp4`: evaluation rollouts of a run's latest checkpoint (its greedy
// policy, as `lesson eval` runs it) rendered headless (envs/maze/render.h) and encoded by
// ffmpeg. Each frame shows the maze from above with the goal's success disc, the subgoal where
// it is a world position (Oracle), and for learned subgoal spaces an inset of the episode in
// phi space with the current subgoal; a caption gives the goal, episode, step and outcome.
#pragma once

#include <filesystem>
#include <string>

namespace lesson::exp {

struct VideoOptions {
  std::filesystem::path out;  // its extension picks ffmpeg's container (.mp4, .mkv, .gif, ...)
  std::string goal = "hard";  // hard: the fixed evaluation goal; random: training goals
  int episodes = 1;
  int width = 640, height = 480;  // even (the yuv420p video ffmpeg writes needs it)
  int fps = 25;  // one frame per env step
};

struct VideoResult {
  long frames = 0;
  int successes = 0;
};

// Writes options.out atomically (ffmpeg encodes to a temporary name in the same folder).
// Throws std::runtime_error naming what failed: a run without a maze, a missing ffmpeg, or
// ffmpeg's own last line.
VideoResult record_video(const std::filesystem::path& run, const VideoOptions& options);

}  // namespace lesson::exp
