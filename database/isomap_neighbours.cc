// Brute-force k nearest neighbours for Isomap and for placing new points: squared distances
// from the product expansion as blocked float matrix products, a vector prefilter against
// each list's current bound, and the surviving candidates re-ranked on exact distances.

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "base/check.h"
#include "database/isomap_internal.h"

namespace efase::database::isomap_internal {
namespace {

using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Query rows and reference columns per block of products: 128 × 512 floats (256 KiB) stay in
// the second-level cache while they are scanned.
constexpr int kRowBlock = 128;
constexpr int kColumnBlock = 512;
// Rows and columns of a block of the symmetric products of points with themselves.
constexpr int kSelfBlock = 256;
// Candidates kept beyond k on the approximate distances before the exact re-ranking: the
// expansion |q|² + |r|² − 2 q·r loses a few bits, enough to swap near-equal neighbours.
constexpr int kCandidateMargin = 4;

constexpr float kInfinity = std::numeric_limits<float>::infinity();

// The first block of eight columns from `c` on with a product at or below `row_bound` or, when
// `column_bounds` is given, at or below its column's bound; or a column at most 7 before the
// end. Nearly all blocks hold no candidate, and this skips them four columns an instruction.
inline int SkipBlocks(
    const float* p, const float* column_bounds, float row_bound, int c, int columns) {
#if defined(__SSE2__)
  const __m128 bound = _mm_set1_ps(row_bound);
  for (; c + 8 <= columns; c += 8) {
    const __m128 a = _mm_loadu_ps(p + c);
    const __m128 b = _mm_loadu_ps(p + c + 4);
    __m128 hit = _mm_or_ps(_mm_cmple_ps(a, bound), _mm_cmple_ps(b, bound));
    if (column_bounds != nullptr) {
      hit = _mm_or_ps(hit, _mm_cmple_ps(a, _mm_loadu_ps(column_bounds + c)));
      hit = _mm_or_ps(hit, _mm_cmple_ps(b, _mm_loadu_ps(column_bounds + c + 4)));
    }
    if (_mm_movemask_ps(hit) != 0) break;
  }
#else
  (void)p;
  (void)column_bounds;
  (void)row_bound;
  (void)columns;
#endif
  return c;
}

// One query row's candidate list: the `capacity` smallest (d2, index) pairs offered so far,
// ascending (lexicographically, so the list does not depend on the order of the offers).
class Candidates {
 public:
  Candidates(float* d2, int32_t* index, int* count, int capacity)
      : d2_(d2), index_(index), count_(count), capacity_(capacity) {}
  // A bound for the prefilter: pairs with d2 above it cannot enter.
  float Bound() const { return *count_ < capacity_ ? kInfinity : d2_[capacity_ - 1]; }
  // Inserts (d2, index) when it is below the last entry or the list is not full; returns
  // whether it did.
  bool Offer(float d2, int32_t index) {
    const auto less = [](float da, int32_t ia, float db, int32_t ib) {
      return da < db || (da == db && ia < ib);
    };
    const bool full = *count_ == capacity_;
    if (full && !less(d2, index, d2_[capacity_ - 1], index_[capacity_ - 1])) return false;
    int pos = full ? capacity_ - 1 : (*count_)++;
    for (; pos > 0 && less(d2, index, d2_[pos - 1], index_[pos - 1]); --pos) {
      d2_[pos] = d2_[pos - 1];
      index_[pos] = index_[pos - 1];
    }
    d2_[pos] = d2;
    index_[pos] = index;
    return true;
  }

 private:
  float* d2_;
  int32_t* index_;
  int* count_;
  int capacity_;
};

// The exact re-ranking of one query row's candidates into its k neighbours.
void RankExactly(const PointMatrix& query,
                 const PointMatrix& reference,
                 Eigen::Index row,
                 int count,
                 const int32_t* candidates,
                 int k,
                 int32_t* index,
                 float* distance,
                 std::vector<std::pair<double, int32_t>>* buffer) {
  EFASE_CHECK(count >= k) << "row " << row << " has " << count << " finite candidates, needs " << k;
  std::vector<std::pair<double, int32_t>>& ranked = *buffer;
  ranked.resize(count);
  for (int c = 0; c < count; ++c) {
    ranked[c] = {ExactSquaredDistance(query, row, reference, candidates[c]), candidates[c]};
  }
  std::sort(ranked.begin(), ranked.end());
  for (int c = 0; c < k; ++c) {
    index[c] = ranked[c].second;
    distance[c] = static_cast<float>(std::sqrt(ranked[c].first));
  }
}

}  // namespace

// `points` less `mean` (accumulated in double), augmented for the product expansion: query
// rows [x, 1, |x|²] against reference rows [−2 y, |y|², 1] multiply to |x|² + |y|² − 2 x·y.
void Augment(const PointMatrix& points,
             const Eigen::RowVectorXd& mean,
             bool query,
             RowMajorF* out) {
  const Eigen::Index d = points.cols();
  out->resize(points.rows(), d + 2);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    double norm = 0;
    for (Eigen::Index c = 0; c < d; ++c) {
      const float v = static_cast<float>(points(i, c) - mean(c));
      (*out)(i, c) = query ? v : -2 * v;
      norm += double{v} * v;
    }
    (*out)(i, d) = query ? 1.0f : static_cast<float>(norm);
    (*out)(i, d + 1) = query ? static_cast<float>(norm) : 1.0f;
  }
}

Eigen::RowVectorXd ColumnMeans(const PointMatrix& points) {
  Eigen::RowVectorXd mean = Eigen::RowVectorXd::Zero(points.cols());
  for (Eigen::Index i = 0; i < points.rows(); ++i) mean += points.row(i).cast<double>();
  return points.rows() > 0 ? Eigen::RowVectorXd(mean / static_cast<double>(points.rows())) : mean;
}

double ExactSquaredDistance(const PointMatrix& a,
                            Eigen::Index i,
                            const PointMatrix& b,
                            Eigen::Index j) {
  double sum = 0;
  for (Eigen::Index c = 0; c < a.cols(); ++c) {
    const double d = double{a(i, c)} - double{b(j, c)};
    sum += d * d;
  }
  return sum;
}

namespace {

// Query points against other reference points: row blocks of queries over column blocks of
// references.
void CrossNeighbours(const PointMatrix& query,
                     const PointMatrix& reference,
                     int k,
                     int capacity,
                     int threads,
                     KnnScratch* scratch,
                     NeighbourLists* out) {
  const int nq = static_cast<int>(query.rows());
  const int nr = static_cast<int>(reference.rows());
  const RowMajorF& aq = scratch->query;
  const RowMajorF& ar = scratch->reference;
  ParallelFor(threads, (nq + kRowBlock - 1) / kRowBlock, [&](int64_t block, int thread) {
    KnnScratch::Thread& t = scratch->threads[thread];
    const int r0 = static_cast<int>(block) * kRowBlock;
    const int rows = std::min(kRowBlock, nq - r0);
    t.d2.resize(static_cast<size_t>(kRowBlock) * capacity);
    t.index.resize(static_cast<size_t>(kRowBlock) * capacity);
    t.counts.assign(kRowBlock, 0);
    const auto list = [&](int r) {
      const size_t at = static_cast<size_t>(r) * capacity;
      return Candidates(t.d2.data() + at, t.index.data() + at, &t.counts[r], capacity);
    };
    for (int c0 = 0; c0 < nr; c0 += kColumnBlock) {
      const int columns = std::min(kColumnBlock, nr - c0);
      t.products.resize(rows, columns);
      t.products.noalias() = aq.middleRows(r0, rows) * ar.middleRows(c0, columns).transpose();
      for (int r = 0; r < rows; ++r) {
        Candidates candidates = list(r);
        const float* p = t.products.data() + static_cast<size_t>(r) * columns;
        float bound = candidates.Bound();
        for (int c = SkipBlocks(p, nullptr, bound, 0, columns); c < columns;) {
          for (const int stop = std::min(columns, c + 8); c < stop; ++c) {
            if (p[c] <= bound && candidates.Offer(p[c], c0 + c)) bound = candidates.Bound();
          }
          c = SkipBlocks(p, nullptr, bound, c, columns);
        }
      }
    }
    for (int r = 0; r < rows; ++r) {
      const size_t at = static_cast<size_t>(r0 + r) * k;
      RankExactly(query,
                  reference,
                  r0 + r,
                  t.counts[r],
                  t.index.data() + static_cast<size_t>(r) * capacity,
                  k,
                  out->index.data() + at,
                  out->distance.data() + at,
                  &t.ranked);
    }
  });
}

// One task of SelfNeighbours: the products of rows [i0, i0 + kSelfBlock) with columns [j0, …),
// each offered to its row's list and, off the diagonal, to its column's list (on the diagonal
// block every pair comes twice, once per row).
void SelfBlock(
    int n, int i0, int j0, int capacity, const KnnScratch& scratch, KnnScratch::Thread* t) {
  const auto list = [&](int i) {
    const size_t at = static_cast<size_t>(i) * capacity;
    return Candidates(t->d2.data() + at, t->index.data() + at, &t->counts[i], capacity);
  };
  const int rows = std::min(kSelfBlock, n - i0);
  const int columns = std::min(kSelfBlock, n - j0);
  const bool diagonal = i0 == j0;
  t->products.resize(rows, columns);
  t->products.noalias() =
      scratch.query.middleRows(i0, rows) * scratch.reference.middleRows(j0, columns).transpose();
  float column_bounds[kSelfBlock];
  for (int c = 0; c < columns; ++c) column_bounds[c] = list(j0 + c).Bound();
  const float* bounds = diagonal ? nullptr : column_bounds;
  for (int r = 0; r < rows; ++r) {
    const int i = i0 + r;
    Candidates row = list(i);
    const float* p = t->products.data() + static_cast<size_t>(r) * columns;
    float bound = row.Bound();
    for (int c = SkipBlocks(p, bounds, bound, 0, columns); c < columns;) {
      for (const int stop = std::min(columns, c + 8); c < stop; ++c) {
        const int j = j0 + c;
        if (j == i) continue;
        if (p[c] <= bound && row.Offer(p[c], j)) bound = row.Bound();
        if (!diagonal && p[c] <= column_bounds[c]) {
          Candidates column = list(j);
          if (column.Offer(p[c], i)) column_bounds[c] = column.Bound();
        }
      }
      c = SkipBlocks(p, bounds, bound, c, columns);
    }
  }
}

// Point i's candidates: the `capacity` smallest of all threads' lists (each the smallest of the
// pairs its thread saw, so together the smallest overall, whatever the threads did).
void MergeLists(const KnnScratch& scratch,
                int i,
                int capacity,
                std::vector<std::pair<float, int32_t>>* merged,
                std::vector<int32_t>* best) {
  merged->clear();
  const size_t at = static_cast<size_t>(i) * capacity;
  for (const KnnScratch::Thread& t : scratch.threads) {
    if (t.counts.size() <= static_cast<size_t>(i)) continue;
    for (int c = 0; c < t.counts[i]; ++c) merged->emplace_back(t.d2[at + c], t.index[at + c]);
  }
  const size_t keep = std::min<size_t>(capacity, merged->size());
  std::partial_sort(merged->begin(), merged->begin() + keep, merged->end());
  best->resize(keep);
  for (size_t c = 0; c < keep; ++c) (*best)[c] = (*merged)[c].second;
}

// Points against themselves: each pair of row blocks once (the products are symmetric). Every
// thread keeps lists for all points, merged at the end.
void SelfNeighbours(const PointMatrix& points,
                    int k,
                    int capacity,
                    int threads,
                    KnnScratch* scratch,
                    NeighbourLists* out) {
  const int n = static_cast<int>(points.rows());
  const int blocks = (n + kSelfBlock - 1) / kSelfBlock;
  std::vector<std::pair<int, int>> pairs;
  for (int a = 0; a < blocks; ++a) {
    for (int b = a; b < blocks; ++b) pairs.emplace_back(a * kSelfBlock, b * kSelfBlock);
  }
  scratch->threads.resize(threads);
  for (KnnScratch::Thread& t : scratch->threads) {
    t.d2.resize(static_cast<size_t>(n) * capacity);
    t.index.resize(static_cast<size_t>(n) * capacity);
    t.counts.assign(n, 0);
  }
  ParallelFor(threads, static_cast<int64_t>(pairs.size()), [&](int64_t task, int thread) {
    SelfBlock(
        n, pairs[task].first, pairs[task].second, capacity, *scratch, &scratch->threads[thread]);
  });
  constexpr int kChunk = 256;
  ParallelFor(threads, (n + kChunk - 1) / kChunk, [&](int64_t task, int thread) {
    std::vector<std::pair<float, int32_t>> merged;
    std::vector<int32_t> best;
    const int i1 = std::min(n, static_cast<int>(task + 1) * kChunk);
    for (int i = static_cast<int>(task) * kChunk; i < i1; ++i) {
      MergeLists(*scratch, i, capacity, &merged, &best);
      const size_t at = static_cast<size_t>(i) * k;
      RankExactly(points,
                  points,
                  i,
                  static_cast<int>(best.size()),
                  best.data(),
                  k,
                  out->index.data() + at,
                  out->distance.data() + at,
                  &scratch->threads[thread].ranked);
    }
  });
}

}  // namespace

void NearestNeighbours(const PointMatrix& query,
                       const PointMatrix& reference,
                       int k,
                       bool exclude_self,
                       int threads,
                       KnnScratch* scratch,
                       NeighbourLists* out) {
  const int nq = static_cast<int>(query.rows());
  const int nr = static_cast<int>(reference.rows());
  EFASE_CHECK(query.cols() == reference.cols()) << "query and reference dimensions differ";
  EFASE_CHECK(!exclude_self || &query == &reference) << "exclude_self needs one matrix";
  EFASE_CHECK(k >= 1 && k <= nr - (exclude_self ? 1 : 0)) << "k = " << k << ", points " << nr;
  const int capacity = std::min(k + kCandidateMargin, nr - (exclude_self ? 1 : 0));
  const Eigen::RowVectorXd mean = ColumnMeans(reference);
  Augment(query, mean, /*query=*/true, &scratch->query);
  Augment(reference, mean, /*query=*/false, &scratch->reference);
  out->k = k;
  out->index.resize(static_cast<size_t>(nq) * k);
  out->distance.resize(static_cast<size_t>(nq) * k);
  const int workers = std::max(threads, 1);
  if (static_cast<int>(scratch->threads.size()) < workers) scratch->threads.resize(workers);
  if (exclude_self) {
    SelfNeighbours(query, k, capacity, workers, scratch, out);
  } else {
    CrossNeighbours(query, reference, k, capacity, workers, scratch, out);
  }
}

}  // namespace efase::database::isomap_internal
