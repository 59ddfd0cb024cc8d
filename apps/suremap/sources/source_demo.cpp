#include "apps/suremap/sources/source_demo.h"

#include <chrono>

#include "apps/suremap/common/json_builder.h"

namespace sure::app {

DemoSource::DemoSource(const DemoSceneOptions& so, const DemoErrors& err, uint32_t seed, int latency)
    : scene_(so), stream_(scene_, err, seed), seed_(seed), latency_(latency) {}

std::string DemoSource::DescribeJson() const {
  return Json().integer("seed", seed_).integer("window_latency", latency_).done();
}

Status DemoSource::Next(std::vector<SourceFrame>* out, bool* done) {
  if (stop_) {
    *done = true;
    return Status::Ok();
  }
  const auto t0 = std::chrono::steady_clock::now();
  SourceFrame sf;
  sf.index = stream_.next_frame();
  DemoView view;
  stream_.Next(&sf.frame, &view);
  gt_.stamps.push_back(sf.index);
  gt_.poses.push_back(view.world_T_cam);
  sf.source_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  out->push_back(std::move(sf));
  *done = stream_.next_frame() >= frames();
  return Status::Ok();
}

// Runs on the streaming thread (deferred): the simulated window draws from the stream's random generator, in
// request order, as before.
WindowTask DemoSource::PrepareWindow(const WindowRequest& r) {
  return [this, frames = r.frames](WindowPrediction* w) {
    *w = stream_.Window(frames, "window_" + std::to_string(frames.back()));
    return Status::Ok();
  };
}

}  // namespace sure::app
