#include "surecore/vocabulary.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "surecore/features_hamming.h"

namespace sure::core {
namespace {

// The nearest word of each descriptor (the lowest index among equals), in chunks of the Hamming matrix.
std::vector<int> NearestWords(const BinaryDescriptor* d, size_t n,
                              const std::vector<BinaryDescriptor>& words) {
  constexpr size_t kChunk = 256;
  std::vector<int> nearest(n);
  std::vector<uint16_t> dist(kChunk * words.size());
  const HammingMatrixFn fn = SelectHammingMatrix().fn;
  for (size_t c0 = 0; c0 < n; c0 += kChunk) {
    const size_t m = std::min(kChunk, n - c0);
    fn(d + c0, m, words.data(), words.size(), dist.data());
    for (size_t k = 0; k < m; ++k) {
      const uint16_t* row = dist.data() + k * words.size();
      nearest[c0 + k] = int(std::min_element(row, row + words.size()) - row);
    }
  }
  return nearest;
}

// Each word ← the bitwise majority of the descriptors assigned to it (a word without any keeps its bits).
void MajorityWords(const std::vector<BinaryDescriptor>& d, const std::vector<int>& assign,
                   std::vector<BinaryDescriptor>* words) {
  std::vector<std::array<int, 256>> ones(words->size(), std::array<int, 256>{});
  std::vector<int> count(words->size(), 0);
  for (size_t k = 0; k < d.size(); ++k) {
    ++count[assign[k]];
    for (int b = 0; b < 256; ++b) ones[assign[k]][b] += int((d[k][b / 64] >> (b % 64)) & 1u);
  }
  for (size_t w = 0; w < words->size(); ++w) {
    if (count[w] == 0) continue;
    BinaryDescriptor x{};
    for (int b = 0; b < 256; ++b)
      if (2 * ones[w][b] > count[w]) x[b / 64] |= uint64_t(1) << (b % 64);
    (*words)[w] = x;
  }
}

}  // namespace

void BowRetriever::Build() {
  std::vector<BinaryDescriptor> all;
  for (const auto& [frame, d] : waiting_) all.insert(all.end(), d.begin(), d.end());
  const size_t k = std::min(all.size(), size_t(std::max(1, cfg_.vocabulary_words)));
  for (size_t w = 0; w < k; ++w) words_.push_back(all[w * all.size() / k]);
  for (int it = 0; it < cfg_.vocabulary_iterations; ++it)
    MajorityWords(all, NearestWords(all.data(), all.size(), words_), &words_);
  std::vector<int> holders(words_.size(), 0);
  for (const auto& [frame, d] : waiting_) {
    std::vector<int> w = NearestWords(d.data(), d.size(), words_);
    std::sort(w.begin(), w.end());
    w.erase(std::unique(w.begin(), w.end()), w.end());
    for (int x : w) ++holders[x];
  }
  const double n = double(waiting_.size());
  idf_.resize(words_.size());
  for (size_t w = 0; w < words_.size(); ++w) idf_[w] = float(std::log(n / std::max(1, holders[w])));
  inverted_.assign(words_.size(), {});
  for (const auto& [frame, d] : waiting_) Index(frame, Transform(d));
  waiting_.clear();
  waiting_.shrink_to_fit();
}

BowRetriever::BowVector BowRetriever::Transform(const std::vector<BinaryDescriptor>& d) const {
  std::map<int, double> tf;
  for (int w : NearestWords(d.data(), d.size(), words_)) tf[w] += idf_[w];
  double sum = 0.0;
  for (const auto& [w, x] : tf) sum += x;
  BowVector v;
  for (const auto& [w, x] : tf)
    if (x > 0) v.emplace_back(w, float(x / sum));
  return v;
}

void BowRetriever::Index(int frame, BowVector v) {
  for (const auto& [w, x] : v) inverted_[w].push_back({frame, x});
  vectors_[frame] = std::move(v);
}

std::map<int, double> BowRetriever::Scores(const BowVector& q) const {
  std::map<int, double> s;
  for (const auto& [w, x] : q)
    for (const Posting& p : inverted_[w]) s[p.frame] += std::min(x, p.weight);
  return s;
}

std::vector<LoopCandidate> BowRetriever::Candidates(int frame, const BowVector& q) const {
  const std::map<int, double> s = Scores(q);
  const auto prev = s.find(last_frame_);
  if (prev == s.end() || !(prev->second > 0)) return {};
  double best = 0.0;
  for (const auto& [f, x] : s)
    if (frame - f > cfg_.min_gap) best = std::max(best, x);
  const double floor = std::max(cfg_.min_bow_score * prev->second, cfg_.bow_retain * best);
  std::vector<LoopCandidate> c;
  for (const auto& [f, x] : s)
    if (frame - f > cfg_.min_gap && x >= floor) c.push_back({frame, f, x / prev->second});
  return SelectCandidates(std::move(c), cfg_);
}

std::vector<LoopCandidate> BowRetriever::QueryAndAdd(int frame, const std::vector<BinaryDescriptor>& d) {
  if (d.empty()) return {};
  if (!ready()) {
    waiting_.emplace_back(frame, d);
    if (int(waiting_.size()) >= cfg_.vocabulary_keyframes) Build();
    last_frame_ = frame;
    return {};
  }
  BowVector q = Transform(d);
  const std::vector<LoopCandidate> raw = Candidates(frame, q);
  std::vector<LoopCandidate> kept;
  for (const LoopCandidate& c : raw)
    if (std::any_of(last_matches_.begin(), last_matches_.end(),
                    [&](int m) { return std::abs(m - c.match) <= cfg_.nms_radius; }))
      kept.push_back(c);
  last_matches_.clear();
  for (const LoopCandidate& c : raw) last_matches_.push_back(c.match);
  Index(frame, std::move(q));
  last_frame_ = frame;
  return kept;
}

void BowRetriever::Remove(int frame) {
  const auto it = vectors_.find(frame);
  if (it != vectors_.end()) {
    for (const auto& [w, x] : it->second)
      std::erase_if(inverted_[w], [frame](const Posting& p) { return p.frame == frame; });
    vectors_.erase(it);
  }
  std::erase_if(waiting_, [frame](const auto& x) { return x.first == frame; });
}

long long BowRetriever::bytes() const {
  long long b = static_cast<long long>(words_.size()) * (sizeof(BinaryDescriptor) + sizeof(float));
  for (const auto& [f, v] : vectors_)
    b += static_cast<long long>(v.size()) * (sizeof(v[0]) + sizeof(Posting));
  for (const auto& [f, d] : waiting_) b += static_cast<long long>(d.size()) * sizeof(BinaryDescriptor);
  return b;
}

}  // namespace sure::core
