// Test support for the network suites (test_aggregator, test_stream, test_window): a minimal safetensors
// reader for the golden outputs, the lingbot-tiny-a case (frames, converted model), and the error measure of
// the acceptance criteria, max|Δ| / max|ref|.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "runtime/format/json.h"
#include "runtime/image/image.h"
#include "runtime/network/model.h"
#include "runtime/stream/session.h"
#include "runtime/stream/window.h"
#include "tests/test_support.h"

namespace sure::test {

struct GoldenTensor {
  std::vector<int64_t> shape;
  std::vector<float> data;
};

// F32 tensors of a safetensors file by name; false (with *err) on a malformed file.
inline bool read_safetensors(const std::string& path, std::map<std::string, GoldenTensor>* out,
                             std::string* err) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return *err = "cannot open " + path, false;
  std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (bytes.size() < 8) return *err = path + ": too short", false;
  uint64_t n = 0;
  for (int b = 7; b >= 0; --b) n = (n << 8) | static_cast<unsigned char>(bytes[b]);
  if (8 + n > bytes.size()) return *err = path + ": header length out of range", false;
  JsonValue h;
  if (Status st = json_parse(std::string_view(bytes).substr(8, n), &h); !st.ok() || !h.is_object())
    return *err = path + ": bad header", false;
  const size_t base = 8 + n;
  for (const auto& [name, v] : h.members()) {
    if (name == "__metadata__") continue;
    const JsonValue* dt = v.find("dtype");
    const JsonValue* sh = v.find("shape");
    const JsonValue* off = v.find("data_offsets");
    if (!dt || !sh || !off || dt->as_string() != "F32")
      return *err = path + ": tensor " + name + " not F32", false;
    GoldenTensor t;
    for (const auto& d : sh->items()) t.shape.push_back(d.as_int());
    const int64_t a = off->items()[0].as_int(), b = off->items()[1].as_int();
    if (base + b > bytes.size() || b < a || (b - a) % 4)
      return *err = path + ": bad offsets for " + name, false;
    t.data.resize((b - a) / 4);
    std::memcpy(t.data.data(), bytes.data() + base + a, b - a);
    (*out)[name] = std::move(t);
  }
  return true;
}

// max|a − ref| / max|ref| (max|a − ref| when ref is all zero).
inline double rel_max_err(const float* a, const float* ref, size_t n) {
  double d = 0, m = 0;
  for (size_t i = 0; i < n; ++i) {
    d = std::max(d, std::fabs(static_cast<double>(a[i]) - ref[i]));
    m = std::max(m, std::fabs(static_cast<double>(ref[i])));
  }
  return m > 0 ? d / m : d;
}
inline double rel_max_err(const std::vector<float>& a, const std::vector<float>& ref) {
  if (a.size() != ref.size()) return 1e30;
  return rel_max_err(a.data(), ref.data(), a.size());
}

inline const char* kTinyCase = "golden/lingbot-tiny-a";

// The lingbot-tiny-a case: its 12 frames and expected tensors, and the golden .pt converted once per process.
struct TinyCase {
  std::filesystem::path dir;
  std::map<std::string, GoldenTensor> expected;
  std::vector<ImageU8> frames;
  std::string surew;               // converted model
  std::string error;               // non-empty when loading failed
  JsonValue model_config;          // config.json "model"
  int n = 0, k = 0, N = 0;         // config.json "streaming"
  std::vector<int> window_frames;  // config.json "window"."frame_indices"
};

// Converts `in` (.pt / .safetensors) to the .surew `out`, with the architecture facts the shapes cannot tell
// (selected layers, head counts, iterations) taken from the case's config.json "model" (golden_tiny.cpp).
// With merge (a sigma-head checkpoint) its tensors go in under "sigma_head." with sigma_heads attention
// heads. dtype: as surew convert --dtype.
Status convert_golden(const std::string& in, const JsonValue& model_config, const std::string& out,
                      const std::string& merge = "", int sigma_heads = 0, DType dtype = DType::f32);

inline const TinyCase& tiny_case() {
  static const TinyCase c = [] {
    TinyCase t;
    t.dir = shared_dir() / kTinyCase;
    if (!read_safetensors((t.dir / "expected.safetensors").string(), &t.expected, &t.error)) return t;
    for (int i = 0; i < 12; ++i) {
      char name[32];
      std::snprintf(name, sizeof(name), "frames/%03d.png", i);
      ImageU8 img;
      if (Status st = load_image((t.dir / name).string(), &img); !st.ok()) {
        t.error = st.message();
        return t;
      }
      t.frames.push_back(std::move(img));
    }
    std::ifstream cf(t.dir / "config.json");
    const std::string text((std::istreambuf_iterator<char>(cf)), std::istreambuf_iterator<char>());
    JsonValue cfg;
    if (Status st = json_parse(text, &cfg); !st.ok()) {
      t.error = "config.json: " + st.message();
      return t;
    }
    const JsonValue* s = cfg.find("streaming");
    const JsonValue* w = cfg.find("window");
    if (!s || !w || !s->find("num_scale_frames") || !s->find("kv_cache_sliding_window") ||
        !s->find("keyframe_interval") || !w->find("frame_indices")) {
      t.error = "config.json: streaming / window settings missing";
      return t;
    }
    t.n = static_cast<int>(s->find("num_scale_frames")->as_int());
    t.k = static_cast<int>(s->find("kv_cache_sliding_window")->as_int());
    t.N = static_cast<int>(s->find("keyframe_interval")->as_int());
    for (const auto& v : w->find("frame_indices")->items())
      t.window_frames.push_back(static_cast<int>(v.as_int()));
    t.surew = (tmp_dir("runtime-net") / "lingbot-tiny-a.surew").string();
    if (!cfg.find("model")) {
      t.error = "config.json: no model section";
      return t;
    }
    t.model_config = *cfg.find("model");
    if (Status st = convert_golden((t.dir / "weights.pt").string(), t.model_config, t.surew); !st.ok())
      t.error = st.message();
    return t;
  }();
  return c;
}

// The model opened once per precision.
inline const Model* tiny_model(Precision p) {
  static std::unique_ptr<Model> models[3];
  auto& m = models[static_cast<int>(p)];
  if (!m && tiny_case().error.empty()) {
    if (Status st = Model::open(tiny_case().surew, p, &m); !st.ok()) {
      std::fprintf(stderr, "%s\n", st.message().c_str());
      return nullptr;
    }
  }
  return m.get();
}

// The case's model with the sigma head of golden/lingbot-tiny-a/sigma_head merged in (fp32), and that
// folder's expected tensors; null (with a message) when unavailable.
struct SigmaCase {
  std::unique_ptr<Model> model;  // fp32
  std::string surew;             // the merged file
  std::map<std::string, GoldenTensor> expected;
  std::vector<std::pair<int, int>> pairs;  // (t−1, t)
  std::string error;
};
inline const SigmaCase& sigma_case() {
  static const SigmaCase c = [] {
    SigmaCase s;
    const TinyCase& t = tiny_case();
    if (!t.error.empty()) {
      s.error = t.error;
      return s;
    }
    const auto dir = t.dir / "sigma_head";
    if (!read_safetensors((dir / "expected.safetensors").string(), &s.expected, &s.error)) return s;
    std::ifstream cf(dir / "config.json");
    const std::string text((std::istreambuf_iterator<char>(cf)), std::istreambuf_iterator<char>());
    JsonValue cfg;
    if (Status st = json_parse(text, &cfg); !st.ok()) {
      s.error = st.message();
      return s;
    }
    const JsonValue* head = cfg.find("head");
    const JsonValue* pairs = cfg.find("pairs");
    if (!head || !head->find("num_heads") || !pairs) {
      s.error = "sigma config.json: head / pairs missing";
      return s;
    }
    for (const auto& p : pairs->items())
      s.pairs.emplace_back(static_cast<int>(p.find("frame_tm1")->as_int()),
                           static_cast<int>(p.find("frame_t")->as_int()));
    const std::string out = (tmp_dir("runtime-net") / "lingbot-tiny-a-sigma.surew").string();
    if (Status st = convert_golden((t.dir / "weights.pt").string(), t.model_config, out,
                                   (dir / "weights.pt").string(),
                                   static_cast<int>(head->find("num_heads")->as_int()));
        !st.ok()) {
      s.error = st.message();
      return s;
    }
    s.surew = out;
    if (Status st = Model::open(out, Precision::fp32, &s.model); !st.ok()) s.error = st.message();
    return s;
  }();
  return c;
}

// The sigma case's merged model opened once per precision; null when unavailable.
inline const Model* sigma_model(Precision p) {
  static std::unique_ptr<Model> models[3];
  auto& m = models[static_cast<int>(p)];
  if (!m && sigma_case().error.empty()) {
    if (Status st = Model::open(sigma_case().surew, p, &m); !st.ok()) {
      std::fprintf(stderr, "%s\n", st.message().c_str());
      return nullptr;
    }
  }
  return m.get();
}

// max over the case's pairs of max|Δ|/max|ref| of the streamed log σ² (frame t of pair (t−1, t)).
inline double sigma_stream_error(const std::vector<FrameOutput>& out) {
  const SigmaCase& sc = sigma_case();
  double e = 0;
  for (size_t p = 0; p < sc.pairs.size(); ++p) {
    const size_t t = static_cast<size_t>(sc.pairs[p].second);
    if (t >= out.size()) return 1e30;
    e = std::max(
        e, rel_max_err(out[t].sigma_logvar, sc.expected.at("pair" + std::to_string(p) + ".log_var").data));
  }
  return e;
}

// The case's (n, k, N) at `threads`.
inline SessionOptions tiny_session_options(int threads) {
  const TinyCase& c = tiny_case();
  SessionOptions o;
  o.scale_frames = c.n;
  o.window = c.k;
  o.keyframe_interval = c.N;
  o.threads = threads;
  return o;
}

// Streams every frame of the case with its (n, k, N); outputs sorted by frame index.
inline Status run_tiny_stream(const Model& m, int threads, bool intermediates, std::vector<FrameOutput>* out,
                              int64_t* memory = nullptr, std::optional<kernels::KvType> kv_type = {}) {
  const TinyCase& c = tiny_case();
  SessionOptions o = tiny_session_options(threads);
  o.precision = m.precision();
  o.kv_type = kv_type;
  o.keep_intermediates = intermediates;
  std::unique_ptr<StreamingSession> s;
  SURE_RETURN_IF_ERROR(StreamingSession::create(m, c.frames[0].height, c.frames[0].width, o, &s));
  out->clear();
  for (const ImageU8& f : c.frames) SURE_RETURN_IF_ERROR(s->push(f, out));
  SURE_RETURN_IF_ERROR(s->finish(out));
  if (memory) *memory = s->memory_bytes();
  std::sort(out->begin(), out->end(),
            [](const FrameOutput& a, const FrameOutput& b) { return a.index < b.index; });
  return Status::Ok();
}

// The case's full-attention window run.
inline Status run_tiny_window(const Model& m, int threads, std::vector<FrameOutput>* out) {
  const TinyCase& c = tiny_case();
  std::vector<const ImageU8*> frames;
  for (int i : c.window_frames) frames.push_back(&c.frames[i]);
  WindowOptions o;
  o.threads = threads;
  o.precision = m.precision();
  return run_window(m, frames, o, out);
}

// Concatenation of one field over frames (for comparing [S, ...] tensors).
template <class Get>
std::vector<float> gather(const std::vector<FrameOutput>& frames, Get get) {
  std::vector<float> v;
  for (const FrameOutput& f : frames) {
    const auto& x = get(f);
    v.insert(v.end(), std::begin(x), std::end(x));
  }
  return v;
}

}  // namespace sure::test
