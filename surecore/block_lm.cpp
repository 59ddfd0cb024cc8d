#include "surecore/block_lm.h"

namespace sure::core {
namespace detail {
// block_lm_avx2.cpp (3 ≤ D ≤ 8).
template <int D>
void subtract_abt__avx2(double* C, const double* A, const double* B);
}  // namespace detail
namespace {

// AMD on the block graph of the free variables; returns old -> new.
std::vector<int> amd_order(int n, const std::vector<std::pair<int, int>>& var_pairs) {
  std::vector<Eigen::Triplet<double>> pattern;
  pattern.reserve(n + 2 * var_pairs.size());
  for (int v = 0; v < n; ++v) pattern.emplace_back(v, v, 1.0);
  for (const auto& [a, b] : var_pairs) pattern.emplace_back(a, b, 1.0), pattern.emplace_back(b, a, 1.0);
  Eigen::SparseMatrix<double> B(n, n);
  B.setFromTriplets(pattern.begin(), pattern.end());
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> pinv;
  Eigen::AMDOrdering<int>()(B, pinv);
  const Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> perm = pinv.inverse();
  return std::vector<int>(perm.indices().data(), perm.indices().data() + n);
}

// Symbolic factorisation: column j of L holds the rows of H's column j and those of its children in the
// elimination tree (parent = first row below the diagonal).
void symbolic(int n, const std::vector<std::pair<int, int>>& var_pairs, BlockPattern* p) {
  std::vector<std::vector<int>> lower(n), children(n), col_rows(n);
  for (const auto& [a, b] : var_pairs) lower[std::min(a, b)].push_back(std::max(a, b));
  std::vector<int> mark(n, -1);
  for (int j = 0; j < n; ++j) {
    std::vector<int>& s = col_rows[j];
    mark[j] = j;
    auto add = [&](int r) {
      if (mark[r] != j) mark[r] = j, s.push_back(r);
    };
    for (int r : lower[j]) add(r);
    for (int c : children[j])
      for (int r : col_rows[c])
        if (r != j) add(r);
    std::sort(s.begin(), s.end());
    if (!s.empty()) children[s.front()].push_back(j);
  }
  p->col_start.assign(n + 1, 0);
  p->rows.clear();
  for (int j = 0; j < n; ++j) {
    p->col_start[j + 1] = p->col_start[j] + 1 + static_cast<int>(col_rows[j].size());
    p->rows.push_back(j);  // the diagonal block first
    p->rows.insert(p->rows.end(), col_rows[j].begin(), col_rows[j].end());
  }
}

template <int D>
void subtract_abt_eigen(double* C, const double* A, const double* B) {
  using Block = Eigen::Matrix<double, D, D>;
  Eigen::Map<Block>(C).noalias() -= Eigen::Map<const Block>(A) * Eigen::Map<const Block>(B).transpose();
}

// The tables, best first, the reference last (kernels/registry.h); D = 1 has the reference only.
using kernels::FnVariant;
using kernels::Isa;
constexpr FnVariant<SubtractABtFn> kSubtract1[] = {
    {{"f64_subtract_abt_1x1__scalar", Isa::scalar}, subtract_abt_eigen<1>},
};
constexpr FnVariant<SubtractABtFn> kSubtract3[] = {
    SURE_IF_AVX2({{"f64_subtract_abt_3x3__avx2", Isa::avx2}, detail::subtract_abt__avx2<3>}){
        {"f64_subtract_abt_3x3__scalar", Isa::scalar}, subtract_abt_eigen<3>},
};
constexpr FnVariant<SubtractABtFn> kSubtract6[] = {
    SURE_IF_AVX2({{"f64_subtract_abt_6x6__avx2", Isa::avx2}, detail::subtract_abt__avx2<6>}){
        {"f64_subtract_abt_6x6__scalar", Isa::scalar}, subtract_abt_eigen<6>},
};
constexpr FnVariant<SubtractABtFn> kSubtract7[] = {
    SURE_IF_AVX2({{"f64_subtract_abt_7x7__avx2", Isa::avx2}, detail::subtract_abt__avx2<7>}){
        {"f64_subtract_abt_7x7__scalar", Isa::scalar}, subtract_abt_eigen<7>},
};

}  // namespace

template <>
std::span<const kernels::FnVariant<SubtractABtFn>> SubtractABtVariants<1>() {
  return kSubtract1;
}
template <>
std::span<const kernels::FnVariant<SubtractABtFn>> SubtractABtVariants<3>() {
  return kSubtract3;
}
template <>
std::span<const kernels::FnVariant<SubtractABtFn>> SubtractABtVariants<6>() {
  return kSubtract6;
}
template <>
std::span<const kernels::FnVariant<SubtractABtFn>> SubtractABtVariants<7>() {
  return kSubtract7;
}

BlockPattern BuildBlockPattern(const std::vector<std::pair<int, int>>& pairs,
                               const std::vector<bool>& fixed) {
  BlockPattern p;
  p.var_of_node.assign(fixed.size(), -1);
  for (size_t k = 0; k < fixed.size(); ++k)
    if (!fixed[k]) p.var_of_node[k] = p.num_vars++;
  const int n = p.num_vars;
  auto var_pairs = [&] {
    std::vector<std::pair<int, int>> vp;
    for (const auto& [i, j] : pairs) {
      const int a = p.var_of_node[i], b = p.var_of_node[j];
      if (a >= 0 && b >= 0 && a != b) vp.emplace_back(a, b);
    }
    return vp;
  };
  const std::vector<int> perm = amd_order(n, var_pairs());
  for (int& v : p.var_of_node)
    if (v >= 0) v = perm[v];
  symbolic(n, var_pairs(), &p);
  auto find = [&](int r, int c) {  // index in L of block (r, c), r ≥ c
    if (r == c) return p.col_start[c];
    return static_cast<int>(
        std::lower_bound(p.rows.begin() + p.col_start[c] + 1, p.rows.begin() + p.col_start[c + 1], r) -
        p.rows.begin());
  };
  // H's blocks: the n diagonal ones first, then one per distinct off-diagonal pair.
  std::vector<int> h_of_l(p.rows.size(), -1);
  p.h_block.clear();
  for (int v = 0; v < n; ++v) h_of_l[p.col_start[v]] = v, p.h_block.push_back(p.col_start[v]);
  p.pair_blocks.assign(pairs.size(), {});
  for (size_t e = 0; e < pairs.size(); ++e) {
    const int a = p.var_of_node[pairs[e].first], b = p.var_of_node[pairs[e].second];
    BlockPattern::PairBlocks& pb = p.pair_blocks[e];
    pb.a = a, pb.b = b, pb.ii = a, pb.jj = b;
    if (a >= 0 && b >= 0 && a != b) {
      const int l = find(std::max(a, b), std::min(a, b));
      if (h_of_l[l] < 0) h_of_l[l] = static_cast<int>(p.h_block.size()), p.h_block.push_back(l);
      pb.ij = h_of_l[l];
      pb.ij_transposed = a < b;  // the stored lower block (b, a) is H_ijᵀ
    }
  }
  return p;
}

}  // namespace sure::core
