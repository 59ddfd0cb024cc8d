#include "surecore/features.h"

#include <algorithm>
#include <bit>
#include <cmath>

#include "surecore/features_hamming.h"

namespace sure::core {
namespace {

constexpr int kPatchRadius = 15;  // orientation disc
constexpr int kTestRadius = 13;   // binary tests (stay inside the disc once rotated)
constexpr int kBorder = kPatchRadius + 2;

// The radius-3 Bresenham circle of FAST, clockwise from the top.
constexpr int kCircle[16][2] = {{0, -3}, {1, -3}, {2, -2}, {3, -1}, {3, 0},  {3, 1},   {2, 2},   {1, 3},
                                {0, 3},  {-1, 3}, {-2, 2}, {-3, 1}, {-3, 0}, {-3, -1}, {-2, -2}, {-1, -3}};

// FAST-9 score at (x, y): the largest margin m such that 9 contiguous circle pixels all exceed c + m (or all
// lie below c − m); 0 when no arc clears the threshold t.
int FastScore(const GrayView& g, int x, int y, int t) {
  const int c = g.at(x, y);
  int d[16];
  for (int k = 0; k < 16; ++k) d[k] = g.at(x + kCircle[k][0], y + kCircle[k][1]) - c;
  // An arc of 9 covers at least two of the four compass pixels: reject early.
  int bright = 0, dark = 0;
  for (int k = 0; k < 16; k += 4) bright += d[k] > t, dark += d[k] < -t;
  if (bright < 2 && dark < 2) return 0;
  int best = 0;
  for (int s = 0; s < 16; ++s) {
    int lo = 255, hi = 255;  // min of d (bright arc) and of −d (dark arc) over the arc starting at s
    for (int k = 0; k < 9; ++k) {
      const int v = d[(s + k) & 15];
      lo = std::min(lo, v);
      hi = std::min(hi, -v);
    }
    best = std::max({best, lo, hi});
  }
  return best > t ? best : 0;
}

struct Corner {
  int x, y, score;
};

std::vector<Corner> DetectCorners(const GrayView& g, int t) {
  std::vector<int> score(static_cast<size_t>(g.w) * g.h, 0);
  for (int y = kBorder; y < g.h - kBorder; ++y)
    for (int x = kBorder; x < g.w - kBorder; ++x)
      score[static_cast<size_t>(y) * g.w + x] = FastScore(g, x, y, t);
  std::vector<Corner> corners;
  for (int y = kBorder; y < g.h - kBorder; ++y)
    for (int x = kBorder; x < g.w - kBorder; ++x) {
      const int s = score[static_cast<size_t>(y) * g.w + x];
      bool peak = s > 0;
      for (int dy = -1; dy <= 1 && peak; ++dy)
        for (int dx = -1; dx <= 1 && peak; ++dx) {
          const int o = score[static_cast<size_t>(y + dy) * g.w + x + dx];
          // Ties go to the first pixel in raster order.
          peak = (dy == 0 && dx == 0) || o < s || (o == s && (dy > 0 || (dy == 0 && dx > 0)));
        }
      if (peak) corners.push_back({x, y, s});
    }
  return corners;
}

// The strongest corners, at most max / grid² per cell first, then the best of the rest up to max.
std::vector<Corner> SelectSpread(std::vector<Corner> c, int w, int h, const FeatureConfig& cfg) {
  const auto stronger = [](const Corner& a, const Corner& b) {
    return a.score != b.score ? a.score > b.score : (a.y != b.y ? a.y < b.y : a.x < b.x);
  };
  std::sort(c.begin(), c.end(), stronger);
  const int cells = cfg.grid * cfg.grid, per_cell = std::max(1, cfg.max_features / cells);
  std::vector<int> taken(cells, 0);
  std::vector<Corner> kept, rest;
  for (const Corner& k : c) {
    const int cell = (k.y * cfg.grid / h) * cfg.grid + k.x * cfg.grid / w;
    (taken[cell]++ < per_cell ? kept : rest).push_back(k);
  }
  for (const Corner& k : rest)
    if (int(kept.size()) < cfg.max_features) kept.push_back(k);
  if (int(kept.size()) > cfg.max_features) kept.resize(cfg.max_features);
  return kept;
}

// Binomial [1 4 6 4 1] / 16 smoothing in both axes (edges clamped).
std::vector<uint8_t> Smooth(const GrayView& g) {
  const int w = g.w, h = g.h;
  std::vector<int> tmp(static_cast<size_t>(w) * h);
  std::vector<uint8_t> out(static_cast<size_t>(w) * h);
  static constexpr int kTap[5] = {1, 4, 6, 4, 1};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      int s = 0;
      for (int k = -2; k <= 2; ++k) s += kTap[k + 2] * g.at(std::clamp(x + k, 0, w - 1), y);
      tmp[static_cast<size_t>(y) * w + x] = s;
    }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      int s = 0;
      for (int k = -2; k <= 2; ++k)
        s += kTap[k + 2] * tmp[static_cast<size_t>(std::clamp(y + k, 0, h - 1)) * w + x];
      out[static_cast<size_t>(y) * w + x] = static_cast<uint8_t>((s + 128) >> 8);
    }
  return out;
}

// The 256 test pairs: uniform in the radius-13 disc, from a fixed splitmix64 sequence (same on every
// platform).
const std::array<std::array<int8_t, 4>, 256>& TestPairs() {
  static const auto pairs = [] {
    std::array<std::array<int8_t, 4>, 256> p{};
    uint64_t state = 0x5eed0f0b5eedull;
    const auto next = [&state] {
      uint64_t z = (state += 0x9e3779b97f4a7c15ull);
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
      return z ^ (z >> 31);
    };
    const auto point = [&](int8_t* xy) {
      for (;;) {
        const int x = int(next() % 27) - kTestRadius, y = int(next() % 27) - kTestRadius;
        if (x * x + y * y <= kTestRadius * kTestRadius) {
          xy[0] = int8_t(x), xy[1] = int8_t(y);
          return;
        }
      }
    };
    for (auto& q : p) point(q.data()), point(q.data() + 2);
    return p;
  }();
  return pairs;
}

double Orientation(const GrayView& g, int x, int y) {
  double m10 = 0, m01 = 0;
  for (int dy = -kPatchRadius; dy <= kPatchRadius; ++dy)
    for (int dx = -kPatchRadius; dx <= kPatchRadius; ++dx) {
      if (dx * dx + dy * dy > kPatchRadius * kPatchRadius) continue;
      const int v = g.at(x + dx, y + dy);
      m10 += dx * v;
      m01 += dy * v;
    }
  return std::atan2(m01, m10);
}

BinaryDescriptor Describe(const GrayView& smooth, int x, int y, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  const auto round = [](double v) { return static_cast<int>(v < 0 ? v - 0.5 : v + 0.5); };
  const auto at = [&](int px, int py) {
    const int rx = round(c * px - s * py), ry = round(s * px + c * py);
    return smooth.at(x + rx, y + ry);
  };
  BinaryDescriptor d{};
  const auto& pairs = TestPairs();
  for (int k = 0; k < 256; ++k)
    if (at(pairs[k][0], pairs[k][1]) < at(pairs[k][2], pairs[k][3])) d[k >> 6] |= uint64_t(1) << (k & 63);
  return d;
}

// Bilinear resampling to w × h, pixel centres aligned (x_src = (x + 0.5) · W / w − 0.5, clamped); a
// shrinking step first box-averages the source over the footprint of one output pixel.
std::vector<uint8_t> Resize(const GrayView& g, int w, int h) {
  std::vector<uint8_t> out(static_cast<size_t>(w) * h);
  if (w == g.w && h == g.h) {
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) out[static_cast<size_t>(y) * w + x] = g.at(x, y);
    return out;
  }
  const double sx = double(g.w) / w, sy = double(g.h) / h;
  const int rx = std::max(0, int(sx / 2)), ry = std::max(0, int(sy / 2));  // box half-widths when shrinking
  const auto box = [&](int x, int y) {
    int sum = 0, n = 0;
    for (int dy = -ry; dy <= ry; ++dy)
      for (int dx = -rx; dx <= rx; ++dx, ++n)
        sum += g.at(std::clamp(x + dx, 0, g.w - 1), std::clamp(y + dy, 0, g.h - 1));
    return double(sum) / n;
  };
  for (int y = 0; y < h; ++y) {
    const double v = std::clamp((y + 0.5) * sy - 0.5, 0.0, g.h - 1.0);
    const int y0 = std::min(int(v), std::max(0, g.h - 2)), y1 = std::min(y0 + 1, g.h - 1);
    const double b = v - y0;
    for (int x = 0; x < w; ++x) {
      const double u = std::clamp((x + 0.5) * sx - 0.5, 0.0, g.w - 1.0);
      const int x0 = std::min(int(u), std::max(0, g.w - 2)), x1 = std::min(x0 + 1, g.w - 1);
      const double a = u - x0;
      const double val =
          (1 - b) * ((1 - a) * box(x0, y0) + a * box(x1, y0)) + b * ((1 - a) * box(x0, y1) + a * box(x1, y1));
      out[static_cast<size_t>(y) * w + x] = static_cast<uint8_t>(std::lround(val));
    }
  }
  return out;
}

// All Hamming distances d(a_i, b_j), row-major |a| × |b|: the registry's variant (features_hamming.h).
std::vector<uint16_t> HammingMatrix(const Features& a, const Features& b) {
  std::vector<uint16_t> d(a.size() * b.size());
  SelectHammingMatrix().fn(a.desc.data(), a.size(), b.desc.data(), b.size(), d.data());
  return d;
}

}  // namespace

Features ExtractFeatures(const GrayView& image, const FeatureConfig& cfg) {
  Features f;
  f.w = image.w;
  f.h = image.h;
  if (image.empty() || cfg.grid <= 0 || cfg.levels <= 0 || !(cfg.scale_factor > 1.0)) return f;
  const double base = std::max(1.0, double(cfg.min_working_width) / image.w);  // level 0 ÷ image size
  const double area_ratio = 1.0 / (cfg.scale_factor * cfg.scale_factor);
  double quota = cfg.max_features * (1.0 - area_ratio) / (1.0 - std::pow(area_ratio, cfg.levels));
  double scale = base;  // level size ÷ image size
  for (int level = 0; level < cfg.levels; ++level, scale /= cfg.scale_factor, quota *= area_ratio) {
    const int w = int(std::lround(image.w * scale)), h = int(std::lround(image.h * scale));
    if (w <= 2 * kBorder + 8 || h <= 2 * kBorder + 8) break;
    const std::vector<uint8_t> resized = Resize(image, w, h);
    const GrayView g{resized.data(), w, h, w};
    FeatureConfig lc = cfg;
    lc.max_features = std::max(1, int(std::lround(quota)));
    const std::vector<Corner> corners = SelectSpread(DetectCorners(g, cfg.fast_threshold), w, h, lc);
    const std::vector<uint8_t> smooth = Smooth(g);
    const GrayView sv{smooth.data(), w, h, w};
    for (const Corner& c : corners) {
      f.xy.emplace_back(float((c.x + 0.5) / scale - 0.5), float((c.y + 0.5) / scale - 0.5));
      f.desc.push_back(Describe(sv, c.x, c.y, Orientation(g, c.x, c.y)));
    }
  }
  return f;
}

std::vector<std::pair<int, int>> MatchFeatures(const Features& a, const Features& b,
                                               const FeatureConfig& cfg) {
  const size_t na = a.size(), nb = b.size();
  const std::vector<uint16_t> d = HammingMatrix(a, b);
  std::vector<int> best_in_a(nb, -1);  // for each b: its nearest a (first on ties)
  for (size_t j = 0; j < nb; ++j)
    for (size_t i = 0; i < na; ++i)
      if (best_in_a[j] < 0 || d[i * nb + j] < d[best_in_a[j] * nb + j]) best_in_a[j] = static_cast<int>(i);
  std::vector<std::pair<int, int>> m;
  for (size_t i = 0; i < na; ++i) {
    int best = 1 << 20, second = 1 << 20, index = -1;
    for (size_t j = 0; j < nb; ++j) {
      const int v = d[i * nb + j];
      if (v < best) {
        second = best, best = v, index = static_cast<int>(j);
      } else if (v < second) {
        second = v;
      }
    }
    if (index < 0 || best > cfg.max_hamming || best >= cfg.ratio * second) continue;
    if (best_in_a[index] == static_cast<int>(i)) m.emplace_back(static_cast<int>(i), index);
  }
  return m;
}

std::vector<uint8_t> GrayFromRgb(const uint8_t* rgb, int w, int h, int step, int* out_w, int* out_h) {
  const int gw = step > 0 ? w / step : 0, gh = step > 0 ? h / step : 0;
  *out_w = gw;
  *out_h = gh;
  std::vector<uint8_t> g(static_cast<size_t>(gw) * gh);
  for (int y = 0; y < gh; ++y)
    for (int x = 0; x < gw; ++x) {
      double sum = 0;
      for (int dy = 0; dy < step; ++dy)
        for (int dx = 0; dx < step; ++dx) {
          const uint8_t* p = rgb + (static_cast<size_t>(y * step + dy) * w + x * step + dx) * 3;
          sum += 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
        }
      g[static_cast<size_t>(y) * gw + x] = static_cast<uint8_t>(std::lround(sum / (step * step)));
    }
  return g;
}

}  // namespace sure::core
