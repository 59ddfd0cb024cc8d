// The network block by block against the official model on lingbot-tiny-a: DINO position embedding and patch
// tokens, the aggregator's input tokens (special-token variants), the four collected layers and the camera
// head's iterations, for the first and the last frame of the streaming run (the last one sees eviction,
// trajectory specials and a non-keyframe).
#include <doctest/doctest.h>

#include "tests/runtime/golden_tiny.h"

namespace sure::test {
namespace {

// Tolerances, max|Δ| over the tensor: README of the case §9 (about 30–100× the observed fp32 noise).
constexpr double kPosEmbedTol = 2e-6;    // absolute
constexpr double kDinoTokensTol = 2e-5;  // absolute
constexpr double kTokensTol = 1e-4;      // absolute: tokens_in, agg_out.* (|values| up to ~8)
constexpr double kPoseTol = 1e-4;        // max|Δ| / max|ref|

double max_abs(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) return 1e30;
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::fabs(static_cast<double>(a[i]) - b[i]));
  return d;
}

TEST_CASE(
    "lingbot-tiny-a: DINO, input tokens, collected layers and camera iterations match the official model") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const Model* m = tiny_model(Precision::fp32);
  REQUIRE(m);
  const int C = m->arch().embed_dim;

  // Position embedding resampled to the case's grid (DINO's own, from a session's run state).
  {
    SessionOptions o;
    o.scale_frames = c.n;
    o.window = c.k;
    std::unique_ptr<StreamingSession> s;
    REQUIRE(StreamingSession::create(*m, c.frames[0].height, c.frames[0].width, o, &s).ok());
    const double e = max_abs(s->dino_pos_embed(), c.expected.at("dino_pos_embed").data);
    MESSAGE("dino_pos_embed max|d| = " << e);
    CHECK(e <= kPosEmbedTol);
  }

  std::vector<FrameOutput> out;
  const Status st = run_tiny_stream(*m, 1, true, &out);
  REQUIRE_MESSAGE(st.ok(), st.message());
  REQUIRE(out.size() == c.frames.size());
  for (int f : {0, static_cast<int>(c.frames.size()) - 1}) {
    char prefix[32];
    std::snprintf(prefix, sizeof(prefix), "frame%03d.", f);
    const std::string p = prefix;
    if (!c.expected.count(p + "tokens_in")) continue;
    CAPTURE(f);
    const FrameOutput& o = out[f];
    const double e_dino = max_abs(o.dino_patch_tokens, c.expected.at(p + "dino_patch_tokens").data);
    const double e_tok = max_abs(o.tokens_in, c.expected.at(p + "tokens_in").data);
    MESSAGE(p << "dino_patch_tokens max|d| = " << e_dino << ", tokens_in max|d| = " << e_tok);
    CHECK(e_dino <= kDinoTokensTol);
    CHECK(e_tok <= kTokensTol);
    for (int j = 0; j < 4; ++j) {
      const std::string name = p + "agg_out." + std::to_string(j);
      const std::vector<float>& ref = c.expected.at(name).data;
      REQUIRE(o.agg_out[j].size() == ref.size());
      // The frame half and the global half separately, so a failure points at the block kind.
      double e_frame = 0, e_global = 0;
      for (size_t i = 0; i < ref.size(); ++i) {
        const double d = std::fabs(static_cast<double>(o.agg_out[j][i]) - ref[i]);
        double& e = static_cast<int>(i % (2 * C)) < C ? e_frame : e_global;
        e = std::max(e, d);
      }
      MESSAGE(name << " max|d| frame half = " << e_frame << ", global half = " << e_global);
      CHECK(e_frame <= kTokensTol);
      CHECK(e_global <= kTokensTol);
    }
    const double e_it = rel_max_err(o.pose_enc_iters, c.expected.at(p + "pose_enc_iters").data);
    MESSAGE(p << "pose_enc_iters rel = " << e_it);
    CHECK(e_it <= kPoseTol);
  }
  // Every frame's camera iterations.
  const double e_all = rel_max_err(
      gather(out, [](const FrameOutput& o) -> const std::vector<float>& { return o.pose_enc_iters; }),
      c.expected.at("pose_enc_iters").data);
  MESSAGE("pose_enc_iters (all frames) rel = " << e_all);
  CHECK(e_all <= kPoseTol);
}

}  // namespace
}  // namespace sure::test
