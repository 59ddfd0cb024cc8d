#include "apps/suremap/sim/demo_stream.h"

#include <algorithm>
#include <cmath>

#include "surecore/lie.h"

namespace sure::app {
namespace {
constexpr double kPi = 3.14159265358979323846;
}

DemoStream::DemoStream(const DemoScene& scene, const DemoErrors& err, uint32_t seed)
    : scene_(scene), err_(err), rng_(seed) {
  // Segment levels of log-scale, linearly blended over `ramp` frames at each boundary.
  const int n = scene.options().frames;
  std::uniform_real_distribution<double> level(-err.drift_log_amplitude, err.drift_log_amplitude);
  std::uniform_int_distribution<int> len(err.segment_min, err.segment_max);
  std::vector<double> log_c(n, 0.0);
  int start = 0;
  double prev = level(rng_);
  while (start < n) {
    const int end = std::min(n, start + len(rng_));
    const double cur = level(rng_);
    for (int i = start; i < end; ++i) {
      const double a = std::clamp(static_cast<double>(i - start) / std::max(1, err.ramp), 0.0, 1.0);
      log_c[i] = (1 - a) * prev + a * cur;
    }
    prev = cur;
    start = end;
  }
  drift_.resize(n);
  for (int i = 0; i < n; ++i) drift_[i] = std::exp(log_c[i]);
}

void DemoStream::Next(StreamFrame* f, DemoView* view) {
  const int i = next_++;
  const DemoSceneOptions& o = scene_.options();
  scene_.Render(i, view);
  std::normal_distribution<double> N(0.0, 1.0);
  const double g = err_.global_scale;

  // Pose: chain the true relative motion with the model's errors.
  if (i == 0) {
    raw_prev_ = view->world_T_cam;
    raw_prev_.translation() *= g;
  } else {
    const Eigen::Isometry3d prev_gt = scene_.pose(i - 1);
    const Eigen::Isometry3d rel = prev_gt.inverse() * view->world_T_cam;
    Eigen::Vector3d t = g * drift_[i] * rel.translation();
    const double len = rel.translation().norm();
    t += g * (err_.translation_noise * len + 5e-4) * Eigen::Vector3d(N(rng_), N(rng_), N(rng_));
    double moving_fraction = 0;
    for (uint8_t m : view->moving) moving_fraction += m;
    moving_fraction /= std::max<size_t>(1, view->moving.size());
    const Eigen::Vector3d motion = scene_.moving_offset(i) - scene_.moving_offset(i - 1);
    t -= g * err_.moving_leak * moving_fraction * (prev_gt.linear().transpose() * motion);
    const double rn = err_.rotation_noise_deg * kPi / 180.0;
    Eigen::Isometry3d e = Eigen::Isometry3d::Identity();
    e.linear() = rel.linear() * core::so3_exp(rn * Eigen::Vector3d(N(rng_), N(rng_), N(rng_)));
    e.translation() = t;
    raw_prev_ = raw_prev_ * e;
  }
  f->world_T_cam = raw_prev_;
  f->K = scene_.intrinsics();
  f->w = o.width;
  f->h = o.height;

  // Depth with a smooth per-frame bias and per-pixel noise; σ maps.
  const double ph1 = 2 * kPi * std::uniform_real_distribution<double>(0, 1)(rng_);
  const double ph2 = 2 * kPi * std::uniform_real_distribution<double>(0, 1)(rng_);
  const size_t np = static_cast<size_t>(o.width) * o.height;
  f->depth.resize(np);
  f->log_var_u.resize(np);
  f->log_var_v.resize(np);
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x) {
      const size_t p = static_cast<size_t>(y) * o.width + x;
      const double bias =
          err_.depth_bias * std::sin(2 * kPi * x / o.width + ph1) * std::cos(2 * kPi * y / o.height + ph2);
      const float d = view->depth[p];
      f->depth[p] = d > 0 ? static_cast<float>(g * d * (1 + bias) * (1 + err_.depth_noise * N(rng_))) : 0.0f;
      // Depth edges: relative jump to a 4-neighbour.
      double edge = 0;
      if (x > 0 && x + 1 < o.width && y > 0 && y + 1 < o.height && d > 0) {
        const float nb[4] = {view->depth[p - 1], view->depth[p + 1], view->depth[p - o.width],
                             view->depth[p + o.width]};
        for (float q : nb) edge = std::max(edge, std::abs(q - d) / static_cast<double>(d));
      }
      const double fe = view->flow_error[p];
      const double lv = std::log1p(fe * fe) + (edge > 0.05 ? 1.5 : 0.0) + 0.3 * N(rng_);
      f->log_var_u[p] = static_cast<float>(lv);
      f->log_var_v[p] = static_cast<float>(lv + 0.1 * N(rng_));
    }
  f->rgb = view->rgb;
}

WindowPrediction DemoStream::Window(const std::vector<int>& frames, const std::string& name) const {
  WindowPrediction w;
  w.name = name;
  w.frames = frames;
  const DemoSceneOptions& o = scene_.options();
  w.w = o.width;
  w.h = o.height;
  const double gw = err_.global_scale * err_.window_scale;
  std::normal_distribution<double> N(0.0, 1.0);
  const Eigen::Isometry3d first_inv = scene_.pose(frames.front()).inverse();
  DemoView view;
  for (int id : frames) {
    scene_.Render(id, &view);
    Eigen::Isometry3d P = first_inv * view.world_T_cam;
    P.translation() =
        gw * (P.translation() + err_.window_translation_noise * Eigen::Vector3d(N(rng_), N(rng_), N(rng_)));
    w.world_T_cam.push_back(P);
    std::vector<float> d(view.depth.size());
    for (size_t p = 0; p < d.size(); ++p)
      d[p] = view.depth[p] > 0
                 ? static_cast<float>(gw * view.depth[p] * (1 + err_.window_depth_noise * N(rng_)))
                 : 0.0f;
    w.depth.push_back(std::move(d));
  }
  return w;
}

}  // namespace sure::app
