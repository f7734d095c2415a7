// Headless pictures of a maze env with MuJoCo's own renderer on an OSMesa context (software
// GL, no display): a fixed top-down camera that frames the whole maze, marker spheres drawn
// into the scene (the goal, a subgoal where it is a world position) and an optional inset
// figure (mjvFigure: e.g. the rollout in phi space with its current subgoal). For
// `lesson viz --video`; frames are RGB rows, top row first.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "lesson/envs/maze/maze_env.h"

namespace lesson::envs::maze {

struct Marker {
  std::array<double, 3> position{};  // world x, y, z
  std::array<float, 4> rgba{1, 0, 0, 1};
  double radius = 0.5;
};

// A small 2-D plot drawn over a corner of the frame: up to a few named point series (drawn as
// lines; a one-point series is drawn as a dot).
struct Inset {
  std::string title;
  struct Series {
    std::string name;
    std::vector<std::array<float, 2>> points;
    std::array<float, 4> rgba{1, 1, 1, 1};
  };
  std::vector<Series> series;
  std::array<float, 4> range{0, 1, 0, 1};  // x min, x max, y min, y max
};

class MazeRenderer {
 public:
  // Throws std::runtime_error naming what failed (OSMesa context, MuJoCo's GL context).
  MazeRenderer(const MazeEnv& env, int width, int height);
  ~MazeRenderer();
  MazeRenderer(const MazeRenderer&) = delete;
  MazeRenderer& operator=(const MazeRenderer&) = delete;

  int width() const { return width_; }
  int height() const { return height_; }
  // The env's current state with the markers (and inset and caption, if given) as width x
  // height RGB.
  void render(MazeEnv& env, const std::vector<Marker>& markers, const Inset* inset,
              const std::string& caption, std::vector<uint8_t>& rgb);

 private:
  struct Gl;  // the OSMesa and MuJoCo contexts (render.cc)
  std::unique_ptr<Gl> gl_;
  int width_, height_;
  std::vector<uint8_t> flipped_;
};

}  // namespace lesson::envs::maze
