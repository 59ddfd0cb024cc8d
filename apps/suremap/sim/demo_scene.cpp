#include "apps/suremap/sim/demo_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sure::app {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Slab test of the ray o + t d against an axis-aligned box; entry and exit distances.
bool SlabHit(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& lo,
             const Eigen::Vector3d& hi, double* t_in, double* t_out) {
  double a = -std::numeric_limits<double>::infinity(), b = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (o[k] < lo[k] || o[k] > hi[k]) return false;
      continue;
    }
    double t0 = (lo[k] - o[k]) / d[k], t1 = (hi[k] - o[k]) / d[k];
    if (t0 > t1) std::swap(t0, t1);
    a = std::max(a, t0);
    b = std::min(b, t1);
  }
  *t_in = a;
  *t_out = b;
  return a <= b;
}

uint32_t Hash3(int x, int y, int z) {
  uint32_t h = static_cast<uint32_t>(x) * 73856093u ^ static_cast<uint32_t>(y) * 19349663u ^
               static_cast<uint32_t>(z) * 83492791u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  return h ^ (h >> 15);
}

// Procedural texture: a per-material base colour modulated by 25 cm cells and fine stripes.
void Shade(const Eigen::Vector3d& p, int material, uint8_t* rgb) {
  static const double kBase[8][3] = {{0.85, 0.80, 0.70}, {0.55, 0.45, 0.35}, {0.75, 0.75, 0.80},
                                     {0.35, 0.55, 0.75}, {0.70, 0.35, 0.30}, {0.40, 0.65, 0.40},
                                     {0.80, 0.70, 0.30}, {0.90, 0.20, 0.60}};
  const int ix = static_cast<int>(std::floor(p.x() * 4)), iy = static_cast<int>(std::floor(p.y() * 4)),
            iz = static_cast<int>(std::floor(p.z() * 4));
  const double cell = 0.65 + 0.35 * ((Hash3(ix, iy, iz) & 255u) / 255.0);
  const double stripe = 0.9 + 0.1 * std::sin(23.0 * (p.x() + p.y() + p.z()));
  for (int c = 0; c < 3; ++c)
    rgb[c] = static_cast<uint8_t>(std::clamp(255.0 * kBase[material & 7][c] * cell * stripe, 0.0, 255.0));
}

}  // namespace

DemoScene::DemoScene(const DemoSceneOptions& opt) : opt_(opt) {
  K_ = {opt.fx, opt.fx, 0.5 * (opt.width - 1), 0.5 * (opt.height - 1)};
  room_lo_ = {-4.0, -1.5, -3.0};
  room_hi_ = {4.0, 1.5, 3.0};
  boxes_ = {
      {{3.2, -0.5, -1.0}, {3.9, 1.5, 0.2}, 1},    // cabinet
      {{-2.0, -0.3, 2.5}, {-0.8, 1.5, 2.95}, 2},  // shelf
      {{-3.9, 0.8, -1.5}, {-3.0, 1.5, 1.0}, 3},   // sofa
      {{2.6, 0.9, 2.3}, {3.3, 1.5, 2.9}, 4},      // crate
      {{1.5, 1.1, 2.0}, {2.2, 1.5, 2.8}, 5},      // low box
      {{-0.6, 0.75, -0.4}, {0.6, 1.5, 0.4}, 6},   // table (inside the loop)
  };
  mover_ = {{-0.3, 0.7, -2.6}, {0.3, 1.5, -2.0}, 7};
}

Eigen::Isometry3d DemoScene::pose(int frame) const {
  const double th = 2.0 * kPi * frame / opt_.frames;
  const Eigen::Vector3d p(2.2 * std::cos(th), -0.1 + 0.08 * std::sin(3 * th), 1.4 * std::sin(th));
  const Eigen::Vector3d tangent = Eigen::Vector3d(-2.2 * std::sin(th), 0, 1.4 * std::cos(th)).normalized();
  const Eigen::Vector3d outward = Eigen::Vector3d(std::cos(th), 0, std::sin(th)).normalized();
  const Eigen::Vector3d z = (tangent + 0.9 * outward + Eigen::Vector3d(0, 0.15, 0)).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, 1, 0).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = p;
  return T;
}

Eigen::Vector3d DemoScene::moving_offset(int frame) const {
  return {2.5 * std::sin(2.0 * kPi * frame / 150.0), 0.0, 0.0};
}

bool DemoScene::Cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, int frame, double* t, int* material,
                     bool* moving) const {
  double best = std::numeric_limits<double>::infinity();
  double a, b;
  if (SlabHit(o, d, room_lo_, room_hi_, &a, &b) && b > 0) {  // inside the room: the exit is the wall hit
    best = b;
    const Eigen::Vector3d p = o + b * d;
    *material = p.y() > room_hi_.y() - 1e-6 ? 0 : 2;  // floor / walls and ceiling
    if (std::abs(p.x()) > room_hi_.x() - 1e-6) *material = 0;
  }
  *moving = false;
  for (const Box& bx : boxes_)
    if (SlabHit(o, d, bx.lo, bx.hi, &a, &b) && a > 1e-6 && a < best) best = a, *material = bx.material;
  const Eigen::Vector3d off = moving_offset(frame);
  if (SlabHit(o, d, mover_.lo + off, mover_.hi + off, &a, &b) && a > 1e-6 && a < best)
    best = a, *material = mover_.material, *moving = true;
  *t = best;
  return std::isfinite(best);
}

void DemoScene::Render(int frame, DemoView* view) const {
  const int w = opt_.width, h = opt_.height;
  view->world_T_cam = pose(frame);
  view->depth.assign(static_cast<size_t>(w) * h, 0.0f);
  view->rgb.assign(static_cast<size_t>(w) * h * 3, 0);
  view->moving.assign(static_cast<size_t>(w) * h, 0);
  view->flow_error.assign(static_cast<size_t>(w) * h, 0.0f);
  const Eigen::Isometry3d& T = view->world_T_cam;
  const Eigen::Isometry3d prev_T_world = frame > 0 ? pose(frame - 1).inverse() : T.inverse();
  const Eigen::Vector3d motion = moving_offset(frame) - moving_offset(std::max(frame - 1, 0));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d dir_cam = K_.Unproject(x, y, 1.0);  // z = 1: the hit distance is the z-depth
      const Eigen::Vector3d dir = T.linear() * dir_cam;
      double t;
      int material = 0;
      bool moving = false;
      if (!Cast(T.translation(), dir, frame, &t, &material, &moving)) continue;
      const size_t i = static_cast<size_t>(y) * w + x;
      const Eigen::Vector3d p = T.translation() + t * dir;
      view->depth[i] = static_cast<float>(t);
      Shade(moving ? Eigen::Vector3d(p - moving_offset(frame)) : p, material, &view->rgb[3 * i]);
      if (!moving) continue;
      view->moving[i] = 1;
      // Induced flow assumes p static; the box was at p − motion in the previous frame.
      const Eigen::Vector3d a = prev_T_world * p, b = prev_T_world * (p - motion);
      if (a.z() > 1e-6 && b.z() > 1e-6)
        view->flow_error[i] = static_cast<float>((K_.Project(a) - K_.Project(b)).norm());
    }
}

}  // namespace sure::app
