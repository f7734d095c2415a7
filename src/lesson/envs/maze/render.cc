#include "lesson/envs/maze/render.h"

#include <GL/osmesa.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace lesson::envs::maze {

struct MazeRenderer::Gl {
  OSMesaContext osmesa = nullptr;
  std::vector<uint8_t> buffer;  // OSMesa's RGBA colour buffer (MuJoCo draws offscreen)
  mjvScene scene;
  mjvCamera camera;
  mjvOption option;
  mjrContext context;
  mjvFigure figure;
  bool scene_made = false, context_made = false;
};

MazeRenderer::MazeRenderer(const MazeEnv& env, int width, int height)
    : gl_(std::make_unique<Gl>()), width_(width), height_(height) {
  if (width < 64 || height < 64)
    throw std::invalid_argument(fmt::format("render size {}x{}: at least 64x64", width, height));
  Gl& g = *gl_;
  g.osmesa = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
  if (!g.osmesa) throw std::runtime_error("render: OSMesa could not create a GL context");
  g.buffer.resize(static_cast<size_t>(width) * height * 4);
  if (!OSMesaMakeCurrent(g.osmesa, g.buffer.data(), GL_UNSIGNED_BYTE, width, height))
    throw std::runtime_error("render: OSMesa could not make its GL context current");
  const mjModel* m = env.model();
  mjv_defaultScene(&g.scene);
  mjv_defaultCamera(&g.camera);
  mjv_defaultOption(&g.option);
  mjr_defaultContext(&g.context);
  mjv_defaultFigure(&g.figure);
  mjv_makeScene(m, &g.scene, 2000);
  g.scene_made = true;
  // The offscreen buffer must hold the frame: the model's own size is 640x480.
  mjModel* sized = mj_copyModel(nullptr, m);
  sized->vis.global.offwidth = std::max(width, sized->vis.global.offwidth);
  sized->vis.global.offheight = std::max(height, sized->vis.global.offheight);
  mjr_makeContext(sized, &g.context, mjFONTSCALE_100);
  mj_deleteModel(sized);
  g.context_made = true;
  mjr_setBuffer(mjFB_OFFSCREEN, &g.context);
  if (g.context.currentBuffer != mjFB_OFFSCREEN)
    throw std::runtime_error("render: MuJoCo could not use its offscreen buffer");
  // Top-down over the whole maze (its walls included), x to the right and y up.
  const Layout& lay = env.layout();
  const double s = lay.scaling();
  const double x0 = lay.x_low() - s, x1 = lay.x_high() + s, y0 = lay.y_low() - s, y1 = lay.y_high() + s;
  g.camera.type = mjCAMERA_FREE;
  g.camera.lookat[0] = 0.5 * (x0 + x1);
  g.camera.lookat[1] = 0.5 * (y0 + y1);
  g.camera.lookat[2] = 0.0;
  g.camera.elevation = -90;
  g.camera.azimuth = 90;
  // Distance at which the larger extent fills the 45-degree vertical field of view.
  const double aspect = static_cast<double>(width) / height;
  const double extent = std::max(y1 - y0, (x1 - x0) / aspect);
  g.camera.distance = 0.5 * extent / std::tan(0.5 * m->vis.global.fovy * M_PI / 180.0);
}

MazeRenderer::~MazeRenderer() {
  if (gl_->context_made) mjr_freeContext(&gl_->context);
  if (gl_->scene_made) mjv_freeScene(&gl_->scene);
  if (gl_->osmesa) OSMesaDestroyContext(gl_->osmesa);
}

void MazeRenderer::render(MazeEnv& env, const std::vector<Marker>& markers, const Inset* inset,
                          const std::string& caption, std::vector<uint8_t>& rgb) {
  Gl& g = *gl_;
  if (!OSMesaMakeCurrent(g.osmesa, g.buffer.data(), GL_UNSIGNED_BYTE, width_, height_))
    throw std::runtime_error("render: OSMesa could not make its GL context current");
  mjv_updateScene(env.model(), env.data(), &g.option, nullptr, &g.camera, mjCAT_ALL, &g.scene);
  for (const Marker& mk : markers) {
    if (g.scene.ngeom >= g.scene.maxgeom) break;
    mjvGeom* geom = &g.scene.geoms[g.scene.ngeom++];
    const mjtNum size[3] = {mk.radius, mk.radius, mk.radius};
    const mjtNum pos[3] = {mk.position[0], mk.position[1], mk.position[2]};
    mjv_initGeom(geom, mjGEOM_SPHERE, size, pos, nullptr, mk.rgba.data());
    geom->category = mjCAT_DECOR;
  }
  const mjrRect viewport = {0, 0, width_, height_};
  mjr_render(viewport, &g.scene, &g.context);
  if (inset && !inset->series.empty()) {
    mjvFigure& f = g.figure;
    mjv_defaultFigure(&f);
    std::snprintf(f.title, sizeof(f.title), "%s", inset->title.c_str());
    f.flg_extend = 0;
    f.range[0][0] = inset->range[0];
    f.range[0][1] = inset->range[1];
    f.range[1][0] = inset->range[2];
    f.range[1][1] = inset->range[3];
    f.figurergba[3] = 0.6f;
    f.gridsize[0] = f.gridsize[1] = 3;
    const int lines = std::min<int>(mjMAXLINE, static_cast<int>(inset->series.size()));
    for (int l = 0; l < lines; ++l) {
      const Inset::Series& sr = inset->series[l];
      const int n = std::min<int>(mjMAXLINEPNT, static_cast<int>(sr.points.size()));
      const size_t skip = sr.points.size() - n;  // the latest points when there are too many
      for (int i = 0; i < n; ++i) {
        f.linedata[l][2 * i] = sr.points[skip + i][0];
        f.linedata[l][2 * i + 1] = sr.points[skip + i][1];
      }
      if (n == 1) {  // a dot: a tiny cross
        const float x = sr.points.back()[0], y = sr.points.back()[1];
        const float dx = 0.03f * (inset->range[1] - inset->range[0]);
        const float dy = 0.03f * (inset->range[3] - inset->range[2]);
        const float pts[5][2] = {{x - dx, y}, {x + dx, y}, {x, y}, {x, y + dy}, {x, y - dy}};
        for (int i = 0; i < 5; ++i) {
          f.linedata[l][2 * i] = pts[i][0];
          f.linedata[l][2 * i + 1] = pts[i][1];
        }
        f.linepnt[l] = 5;
      } else {
        f.linepnt[l] = n;
      }
      std::memcpy(f.linergb[l], sr.rgba.data(), 3 * sizeof(float));
      f.linewidth = 2;
      std::snprintf(f.linename[l], sizeof(f.linename[l]), "%s", sr.name.c_str());
    }
    const int w = width_ * 2 / 5, h = height_ * 2 / 5;
    mjr_figure({width_ - w, height_ - h, w, h}, &f, &g.context);
  }
  if (!caption.empty())
    mjr_overlay(mjFONT_NORMAL, mjGRID_TOPLEFT, viewport, caption.c_str(), nullptr, &g.context);
  flipped_.resize(static_cast<size_t>(width_) * height_ * 3);
  mjr_readPixels(flipped_.data(), nullptr, viewport, &g.context);
  rgb.resize(flipped_.size());
  const size_t row = static_cast<size_t>(width_) * 3;
  for (int y = 0; y < height_; ++y)  // GL's first row is the bottom one
    std::memcpy(rgb.data() + y * row, flipped_.data() + (height_ - 1 - y) * row, row);
}

}  // namespace lesson::envs::maze
