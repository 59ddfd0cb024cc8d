#include "surecore/block_lm.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace sure::core {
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

#if defined(__x86_64__)
// N ≤ 4 consecutive doubles of a column in one register (lanes past N read and written as nothing).
template <int N>
__attribute__((target("avx2,fma"))) __m256d load_part(const double* x) {
  if constexpr (N == 4) return _mm256_loadu_pd(x);
  if constexpr (N == 2) return _mm256_castpd128_pd256(_mm_loadu_pd(x));
  return _mm256_maskload_pd(x, _mm256_setr_epi64x(-1, -(N > 1), -(N > 2), 0));
}
template <int N>
__attribute__((target("avx2,fma"))) void store_part(double* x, __m256d v) {
  if constexpr (N == 4) return _mm256_storeu_pd(x, v);
  if constexpr (N == 2) return _mm_storeu_pd(x, _mm256_castpd256_pd128(v));
  _mm256_maskstore_pd(x, _mm256_setr_epi64x(-1, -(N > 1), -(N > 2), 0), v);
}
// C(:, j) −= Σ_k A(:, k) B(j, k) for 3 ≤ D ≤ 8: a column is rows 0..H−1 in one register and the rest (T rows)
// in a second; A's columns stay in registers, one broadcast of B per (j, k).
template <int D>
__attribute__((target("avx2,fma"))) void subtract_abt_avx2(double* C, const double* A, const double* B) {
  constexpr int H = D < 4 ? D : 4, T = D - H;
  __m256d a_head[D], a_tail[D];
  for (int k = 0; k < D; ++k) {
    a_head[k] = load_part<H>(A + D * k);
    if constexpr (T > 0) a_tail[k] = load_part<T>(A + D * k + H);
  }
  for (int j = 0; j < D; ++j) {
    __m256d head = load_part<H>(C + D * j), tail = _mm256_setzero_pd();
    if constexpr (T > 0) tail = load_part<T>(C + D * j + H);
    for (int k = 0; k < D; ++k) {
      const __m256d b = _mm256_broadcast_sd(B + j + D * k);
      head = _mm256_fnmadd_pd(a_head[k], b, head);
      if constexpr (T > 0) tail = _mm256_fnmadd_pd(a_tail[k], b, tail);
    }
    store_part<H>(C + D * j, head);
    if constexpr (T > 0) store_part<T>(C + D * j + H, tail);
  }
}
#endif

template <int D>
using SubtractFn = void (*)(double*, const double*, const double*);
template <int D>
SubtractFn<D> pick_subtract() {
#if defined(__x86_64__)
  if constexpr (D >= 3)
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return subtract_abt_avx2<D>;
#endif
  return subtract_abt_eigen<D>;
}

}  // namespace

template <int D>
void SubtractABt(double* C, const double* A, const double* B) {
  static const SubtractFn<D> fn = pick_subtract<D>();
  fn(C, A, B);
}
template void SubtractABt<1>(double*, const double*, const double*);
template void SubtractABt<3>(double*, const double*, const double*);
template void SubtractABt<6>(double*, const double*, const double*);
template void SubtractABt<7>(double*, const double*, const double*);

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
