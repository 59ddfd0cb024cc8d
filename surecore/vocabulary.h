// Loop retrieval by a bag of binary words (Gálvez-López and Tardós, "Bags of Binary Words for Fast Place
// Recognition in Image Sequences", T-RO 2012: DBoW2) over the keyframes' own ORB descriptors (features.h),
// with a vocabulary built online from the stream (no download):
// clang-format off
//   vocabulary:  the descriptors of the first vocabulary_keyframes keyframes, clustered into vocabulary_words
//                words by k-majority (Hamming k-medians: a word is the bitwise majority of its members; the
//                initial words evenly spaced over the pooled descriptors, so the result is deterministic);
//                idf(w) = log(N / n_w) over those N keyframes (n_w: the keyframes holding w; log N for none);
//   vector:      each descriptor votes for its nearest word; tf-idf weights, L1-normalised;
//   score:       DBoW2's L1 score s(a, b) = 1 − ½ |a − b|₁ = Σ_w min(a_w, b_w), over an inverted index;
//   normalised:  η = s(q, c) / s(q, p), p the keyframe added just before the query q (DBoW2); a candidate
//                needs η ≥ min_bow_score, a score ≥ bow_retain × the best candidate's (ORB-SLAM) and
//                |q − c| > min_gap; per-query NMS and top_k as LoopRetriever;
//   consistency: a candidate is kept only when the query's predecessor had one within nms_radius frames of
//                it (DBoW2's temporal consistency over consecutive queries).
// clang-format on
// Keyframes added before the vocabulary exists are indexed once it is built; they are never queries.
#pragma once

#include <map>
#include <utility>
#include <vector>

#include "surecore/config.h"
#include "surecore/features.h"
#include "surecore/loop_closure.h"

namespace sure::core {

class BowRetriever {
 public:
  explicit BowRetriever(const RetrievalConfig& config) : cfg_(config) {}
  // The candidates of `frame` among the keyframes added before it (best first), then adds it (frames in
  // increasing order; a keyframe without descriptors is skipped).
  std::vector<LoopCandidate> QueryAndAdd(int frame, const std::vector<BinaryDescriptor>& descriptors);
  void Remove(int frame);  // forgets `frame` (if any)
  bool ready() const { return !words_.empty(); }
  long long bytes() const;  // vocabulary, vectors, index and the keyframes waiting for the vocabulary

 private:
  using BowVector = std::vector<std::pair<int, float>>;  // (word, weight), increasing word
  struct Posting {
    int frame = 0;
    float weight = 0;
  };
  void Build();
  BowVector Transform(const std::vector<BinaryDescriptor>& descriptors) const;
  void Index(int frame, BowVector v);
  std::map<int, double> Scores(const BowVector& q) const;  // frame → s(q, frame), for frames sharing a word
  std::vector<LoopCandidate> Candidates(int frame, const BowVector& q) const;

  RetrievalConfig cfg_;
  std::vector<std::pair<int, std::vector<BinaryDescriptor>>> waiting_;  // before the vocabulary exists
  std::vector<BinaryDescriptor> words_;
  std::vector<float> idf_;
  std::map<int, BowVector> vectors_;
  std::vector<std::vector<Posting>> inverted_;  // word → the keyframes holding it, increasing frame
  int last_frame_ = -1;                         // the keyframe added last
  std::vector<int> last_matches_;               // the last query's candidates before the consistency check
};

}  // namespace sure::core
