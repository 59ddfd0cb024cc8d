// A static 3-D k-d tree for nearest-neighbour queries (reconstruction metrics, point-to-point ICP). Built
// once by median splits over an index permutation; points are referenced, not copied (keep them alive).
#pragma once

#include <Eigen/Core>
#include <vector>

namespace sure::core {

class KdTree3 {
 public:
  explicit KdTree3(const std::vector<Eigen::Vector3d>& points);
  // Index of the nearest point and its squared distance; -1 when the tree is empty or none within max_dist2.
  int Nearest(const Eigen::Vector3d& q, double* dist2, double max_dist2 = 1e300) const;
  size_t size() const { return index_.size(); }

 private:
  void Build(int lo, int hi, int depth);
  void Search(int lo, int hi, int depth, const Eigen::Vector3d& q, int* best, double* best_d2) const;
  const std::vector<Eigen::Vector3d>& pts_;
  std::vector<int> index_;  // subtree [lo, hi) has its median at (lo + hi) / 2, split axis = depth % 3
};

}  // namespace sure::core
