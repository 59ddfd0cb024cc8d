#include "surecore/kdtree.h"

#include <algorithm>
#include <numeric>

namespace sure::core {

KdTree3::KdTree3(const std::vector<Eigen::Vector3d>& points) : pts_(points), index_(points.size()) {
  std::iota(index_.begin(), index_.end(), 0);
  Build(0, int(index_.size()), 0);
}

void KdTree3::Build(int lo, int hi, int depth) {
  if (hi - lo <= 1) return;
  const int mid = (lo + hi) / 2, axis = depth % 3;
  std::nth_element(index_.begin() + lo, index_.begin() + mid, index_.begin() + hi,
                   [&](int a, int b) { return pts_[a][axis] < pts_[b][axis]; });
  Build(lo, mid, depth + 1);
  Build(mid + 1, hi, depth + 1);
}

void KdTree3::Search(int lo, int hi, int depth, const Eigen::Vector3d& q, int* best, double* best_d2) const {
  if (hi <= lo) return;
  const int mid = (lo + hi) / 2, axis = depth % 3;
  const Eigen::Vector3d& p = pts_[index_[mid]];
  const double d2 = (p - q).squaredNorm();
  if (d2 < *best_d2) *best_d2 = d2, *best = index_[mid];
  const double diff = q[axis] - p[axis];
  // Near side first, far side only if the splitting plane is closer than the best so far.
  if (diff < 0) {
    Search(lo, mid, depth + 1, q, best, best_d2);
    if (diff * diff < *best_d2) Search(mid + 1, hi, depth + 1, q, best, best_d2);
  } else {
    Search(mid + 1, hi, depth + 1, q, best, best_d2);
    if (diff * diff < *best_d2) Search(lo, mid, depth + 1, q, best, best_d2);
  }
}

int KdTree3::Nearest(const Eigen::Vector3d& q, double* dist2, double max_dist2) const {
  int best = -1;
  double d2 = max_dist2;
  Search(0, int(index_.size()), 0, q, &best, &d2);
  if (dist2) *dist2 = d2;
  return best;
}

}  // namespace sure::core
