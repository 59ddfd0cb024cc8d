#include "runtime/stream/window.h"

#include <memory>

namespace sure {

namespace {

SessionOptions window_session_options(int frames, const WindowOptions& o) {
  SessionOptions s;
  s.scale_frames = frames;  // phase 1 over the whole window
  s.window = 1;             // unused: nothing streams after phase 1
  s.keyframe_interval = 1;
  s.threads = o.threads;
  s.precision = o.precision;
  s.max_frames = frames;
  s.keep_intermediates = o.keep_intermediates;
  s.single_step = true;
  return s;
}

template <class Push>
Status run(const Model& model, int frames, int height, int width, const WindowOptions& o, Push push,
           std::vector<FrameOutput>* out) {
  if (frames < 1) return Status::Error("window: no frames");
  std::unique_ptr<StreamingSession> s;
  SURE_RETURN_IF_ERROR(StreamingSession::create(model, height, width, window_session_options(frames, o), &s));
  out->clear();
  for (int i = 0; i < frames; ++i) SURE_RETURN_IF_ERROR(push(*s, i, out));
  SURE_RETURN_IF_ERROR(s->finish(out));
  if (static_cast<int>(out->size()) != frames)
    return Status::Error(strformat("window: %zu outputs for %d frames", out->size(), frames));
  return Status::Ok();
}

}  // namespace

Status run_window(const Model& model, const std::vector<const ImageU8*>& frames, const WindowOptions& o,
                  std::vector<FrameOutput>* out) {
  if (frames.empty()) return Status::Error("window: no frames");
  const int h = frames[0]->height, w = frames[0]->width;
  return run(
      model, static_cast<int>(frames.size()), h, w, o,
      [&](StreamingSession& s, int i, std::vector<FrameOutput>* o2) { return s.push(*frames[i], o2); }, out);
}

Status run_window_normalized(const Model& model, const std::vector<const float*>& frames, int height,
                             int width, const WindowOptions& o, std::vector<FrameOutput>* out) {
  return run(
      model, static_cast<int>(frames.size()), height, width, o,
      [&](StreamingSession& s, int i, std::vector<FrameOutput>* o2) {
        return s.push_normalized(frames[i], o2);
      },
      out);
}

}  // namespace sure
