#include "surecore/eval/eval_ate.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>

namespace sure::core {

Status ParseAlignment(const std::string& name, Alignment* align) {
  if (name == "none")
    *align = Alignment::kNone;
  else if (name == "se3")
    *align = Alignment::kSE3;
  else if (name == "sim3")
    *align = Alignment::kSim3;
  else
    return Status::Error(strformat("unknown alignment '%s' (expected sim3, se3 or none)", name.c_str()));
  return Status::Ok();
}

Status UmeyamaAlignment(const Eigen::Matrix3Xd& x, const Eigen::Matrix3Xd& y, bool with_scale,
                        UmeyamaResult* out) {
  if (x.cols() != y.cols())
    return Status::Error(strformat("Umeyama: %ld points against %ld", long(x.cols()), long(y.cols())));
  const long n = x.cols();
  if (n < 2) return Status::Error(strformat("Umeyama: needs at least 2 point pairs, got %ld", n));
  const Eigen::Vector3d mean_x = x.rowwise().mean(), mean_y = y.rowwise().mean();  // Eq. 34, 35
  const Eigen::Matrix3Xd xc = x.colwise() - mean_x, yc = y.colwise() - mean_y;
  const double sigma_x = xc.squaredNorm() / double(n);          // Eq. 36
  const Eigen::Matrix3d cov = yc * xc.transpose() / double(n);  // Eq. 38
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d d = svd.singularValues();
  const int rank = int((d.array() > std::numeric_limits<double>::epsilon()).count());
  if (rank < 2) return Status::Error("Umeyama: degenerate covariance rank, alignment is not possible");
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();  // Eq. 43
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) S(2, 2) = -1.0;
  out->R = svd.matrixU() * S * svd.matrixV().transpose();                  // Eq. 40
  out->scale = with_scale ? (d.asDiagonal() * S).trace() / sigma_x : 1.0;  // Eq. 42
  out->t = mean_y - out->scale * (out->R * mean_x);                        // Eq. 41
  if (!out->R.allFinite() || !out->t.allFinite() || !std::isfinite(out->scale))
    return Status::Error("Umeyama: non-finite result (NaN in the input?)");
  return Status::Ok();
}

ErrorStats ComputeErrorStats(const std::vector<double>& e) {
  ErrorStats s;
  s.count = int(e.size());
  if (e.empty()) return s;
  double sum = 0, sse = 0;
  for (double v : e) sum += v, sse += v * v;
  s.sse = sse;
  s.mean = sum / double(e.size());
  s.rmse = std::sqrt(sse / double(e.size()));
  double var = 0;
  for (double v : e) var += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(var / double(e.size()));
  std::vector<double> sorted = e;
  std::sort(sorted.begin(), sorted.end());
  const size_t m = sorted.size() / 2;
  s.median = sorted.size() % 2 ? sorted[m] : 0.5 * (sorted[m - 1] + sorted[m]);
  s.min = sorted.front();
  s.max = sorted.back();
  return s;
}

namespace {

// The long side's shifted stamps, sorted (stable: equal stamps keep their order), non-finite ones left out:
// their distance is never below the initial infinity of the argmin.
struct SortedStamps {
  std::vector<double> value;
  std::vector<size_t> index;
};

SortedStamps SortStamps(const std::vector<double>& stamps, double offset) {
  std::vector<std::pair<double, size_t>> v;
  for (size_t j = 0; j < stamps.size(); ++j)
    if (const double t = stamps[j] + offset; std::isfinite(t)) v.emplace_back(t, j);
  std::stable_sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  SortedStamps s;
  for (const auto& [t, j] : v) s.value.push_back(t), s.index.push_back(j);
  return s;
}

// argmin_j |value_j − t|, the first index on ties (np.argmin over the unsorted stamps): the distance falls
// towards t on both sides, so the nearest values at or below and above t hold it; values of an equal distance
// are adjacent, and each run of equal values starts with its first index. SIZE_MAX when there is none.
size_t Nearest(const SortedStamps& s, double t, double* best_diff) {
  const std::vector<double>& v = s.value;
  const size_t p = std::lower_bound(v.begin(), v.end(), t) - v.begin();
  const auto diff = [&](size_t q) { return std::abs(v[q] - t); };
  *best_diff = std::numeric_limits<double>::infinity();
  if (p < v.size()) *best_diff = diff(p);
  if (p > 0) *best_diff = std::min(*best_diff, diff(p - 1));
  size_t best = SIZE_MAX;
  const auto take_run = [&](size_t q) {  // the run of v[q]: its first element has the smallest index
    const size_t r = std::lower_bound(v.begin(), v.end(), v[q]) - v.begin();
    best = std::min(best, s.index[r]);
    return r;
  };
  for (size_t q = p; q < v.size() && diff(q) == *best_diff;)
    q = std::upper_bound(v.begin(), v.end(), v[take_run(q)]) - v.begin();
  for (size_t q = p; q > 0 && diff(q - 1) == *best_diff;) q = take_run(q - 1);
  return best;
}

}  // namespace

Association AssociateTimestamps(const std::vector<double>& ref_stamps, const std::vector<double>& est_stamps,
                                double max_diff, double est_offset) {
  // evo: associate_trajectories(ref, est): the estimate is "long" only when strictly longer.
  const bool est_longer = est_stamps.size() > ref_stamps.size();
  const std::vector<double>& shorter = est_longer ? ref_stamps : est_stamps;
  const std::vector<double>& longer = est_longer ? est_stamps : ref_stamps;
  const double offset = est_longer ? est_offset : -est_offset;  // applied to the long side's stamps
  const SortedStamps sorted = SortStamps(longer, offset);
  Association a;
  for (size_t i = 0; i < shorter.size(); ++i) {
    double best_diff = 0;
    const size_t best = Nearest(sorted, shorter[i], &best_diff);
    if (best != SIZE_MAX && best_diff <= max_diff) {
      a.ref_index.push_back(int(est_longer ? i : best));
      a.est_index.push_back(int(est_longer ? best : i));
    }
  }
  return a;
}

Status ComputeAtePositions(const Eigen::Matrix3Xd& est, const Eigen::Matrix3Xd& ref, Alignment align,
                           AteResult* out) {
  if (est.cols() != ref.cols())
    return Status::Error(strformat("ATE: %ld estimated positions against %ld reference positions",
                                   long(est.cols()), long(ref.cols())));
  if (est.cols() == 0) return Status::Error("ATE: no pose pairs");
  if (!est.allFinite() || !ref.allFinite()) return Status::Error("ATE: non-finite position (NaN or inf)");
  UmeyamaResult al;
  if (align != Alignment::kNone)
    SURE_CORE_RETURN_IF_ERROR(UmeyamaAlignment(est, ref, align == Alignment::kSim3, &al));
  out->errors.resize(est.cols());
  for (long k = 0; k < est.cols(); ++k)
    out->errors[k] = (al.scale * (al.R * est.col(k)) + al.t - ref.col(k)).norm();
  out->alignment = al;
  out->stats = ComputeErrorStats(out->errors);
  out->pairs = int(est.cols());
  return Status::Ok();
}

Status ComputeAte(const Trajectory& est, const Trajectory& ref, const AteOptions& opt, AteResult* out) {
  std::vector<int> ei, ri;
  int max_pairs;
  if (est.has_stamps() && ref.has_stamps()) {
    if (est.stamps.size() != est.poses.size() || ref.stamps.size() != ref.poses.size())
      return Status::Error("ATE: a trajectory has a different number of stamps and poses");
    const Association a = AssociateTimestamps(ref.stamps, est.stamps, opt.max_diff, opt.est_offset);
    if (a.ref_index.empty())
      return Status::Error(
          strformat("ATE: no matching timestamps within %g s (offset %g s)", opt.max_diff, opt.est_offset));
    ei = a.est_index;
    ri = a.ref_index;
    max_pairs = int(std::min(est.size(), ref.size()));
  } else {
    if (est.size() != ref.size())
      return Status::Error(
          strformat("ATE: trajectories without timestamps must have the same length (%zu vs %zu)", est.size(),
                    ref.size()));
    for (int k = 0; k < int(est.size()); ++k) ei.push_back(k), ri.push_back(k);
    max_pairs = int(est.size());
  }
  const size_t first = opt.skip_first ? 1 : 0;
  if (ei.size() <= first) return Status::Error("ATE: no pose pairs left after skipping the first");
  Eigen::Matrix3Xd x(3, ei.size() - first), y(3, ei.size() - first);
  for (size_t k = first; k < ei.size(); ++k) {
    x.col(k - first) = est.poses[ei[k]].translation();
    y.col(k - first) = ref.poses[ri[k]].translation();
  }
  SURE_CORE_RETURN_IF_ERROR(ComputeAtePositions(x, y, opt.align, out));
  out->max_pairs = max_pairs;
  return Status::Ok();
}

}  // namespace sure::core
