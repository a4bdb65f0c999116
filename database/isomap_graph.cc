// The neighbour graph of Isomap: brute-force k nearest neighbours, the symmetric graph, its
// connected components and the edges scikit-learn adds to join them, and a cache-friendly
// numbering of its nodes.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <thread>
#include <vector>

#include "base/check.h"
#include "database/isomap_internal.h"

namespace efase::database::isomap_internal {
namespace {

using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Query rows and reference columns per block of products: 128 × 512 floats (256 KiB) stay in
// the second-level cache while they are scanned.
constexpr int kRowBlock = 128;
constexpr int kColumnBlock = 512;
// Candidates kept beyond k on the approximate distances before the exact re-ranking: the
// expansion |q|² + |r|² − 2 q·r loses a few bits, enough to swap near-equal neighbours.
constexpr int kCandidateMargin = 4;

constexpr float kInfinity = std::numeric_limits<float>::infinity();

// `points` less the column means (accumulated in double), and each row's squared norm.
void Centre(const PointMatrix& points,
            const Eigen::RowVectorXd& mean,
            PointMatrix* out,
            std::vector<float>* norms) {
  out->resize(points.rows(), points.cols());
  norms->resize(points.rows());
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    double norm = 0;
    for (Eigen::Index c = 0; c < points.cols(); ++c) {
      const float v = static_cast<float>(points(i, c) - mean(c));
      (*out)(i, c) = v;
      norm += double{v} * v;
    }
    (*norms)[i] = static_cast<float>(norm);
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

// Inserts (d2, index) into the ascending list of `count` ≤ capacity entries; equal distances
// keep the earlier (lower) index first.
inline void InsertCandidate(
    float d2, int32_t index, int capacity, int* count, float* ds, int32_t* is) {
  int pos = *count < capacity ? (*count)++ : capacity - 1;
  while (pos > 0 && ds[pos - 1] > d2) {
    ds[pos] = ds[pos - 1];
    is[pos] = is[pos - 1];
    --pos;
  }
  ds[pos] = d2;
  is[pos] = index;
}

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

void ParallelFor(int threads, int64_t tasks, const std::function<void(int64_t, int)>& body) {
  const int workers = static_cast<int>(std::clamp<int64_t>(tasks, 1, std::max(threads, 1)));
  if (workers == 1) {
    for (int64_t t = 0; t < tasks; ++t) body(t, 0);
    return;
  }
  std::atomic<int64_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  const auto work = [&](int thread) {
    try {
      for (int64_t t = next++; t < tasks; t = next++) body(t, thread);
    } catch (...) {
      std::lock_guard lock(error_mutex);
      if (!error) error = std::current_exception();
      next = tasks;  // the others stop at their next task
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(workers - 1);
  for (int w = 1; w < workers; ++w) pool.emplace_back(work, w);
  work(0);
  for (std::thread& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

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
  EFASE_CHECK(!exclude_self || nq == nr) << "exclude_self needs one matrix";
  EFASE_CHECK(k >= 1 && k <= nr - (exclude_self ? 1 : 0)) << "k = " << k << ", points " << nr;
  const int capacity = std::min(k + kCandidateMargin, nr - (exclude_self ? 1 : 0));

  const Eigen::RowVectorXd mean = ColumnMeans(reference);
  Centre(reference, mean, &scratch->reference, &scratch->reference_norms);
  if (!exclude_self) Centre(query, mean, &scratch->query, &scratch->query_norms);
  const PointMatrix& cq = exclude_self ? scratch->reference : scratch->query;
  const std::vector<float>& qn = exclude_self ? scratch->reference_norms : scratch->query_norms;
  const PointMatrix& cr = scratch->reference;
  const std::vector<float>& rn = scratch->reference_norms;

  out->k = k;
  out->index.resize(static_cast<size_t>(nq) * k);
  out->distance.resize(static_cast<size_t>(nq) * k);
  const int workers = std::max(threads, 1);
  if (static_cast<int>(scratch->threads.size()) < workers) scratch->threads.resize(workers);
  const int64_t blocks = (nq + kRowBlock - 1) / kRowBlock;
  ParallelFor(workers, blocks, [&](int64_t block, int thread) {
    KnnScratch::Thread& t = scratch->threads[thread];
    const int r0 = static_cast<int>(block) * kRowBlock;
    const int rows = std::min(kRowBlock, nq - r0);
    t.d2.resize(static_cast<size_t>(kRowBlock) * capacity);
    t.index.resize(static_cast<size_t>(kRowBlock) * capacity);
    int counts[kRowBlock] = {};
    for (int c0 = 0; c0 < nr; c0 += kColumnBlock) {
      const int columns = std::min(kColumnBlock, nr - c0);
      t.products.resize(rows, columns);
      t.products.noalias() = cq.middleRows(r0, rows) * cr.middleRows(c0, columns).transpose();
      for (int r = 0; r < rows; ++r) {
        const int i = r0 + r;
        float* ds = t.d2.data() + static_cast<size_t>(r) * capacity;
        int32_t* is = t.index.data() + static_cast<size_t>(r) * capacity;
        const float* p = t.products.data() + static_cast<size_t>(r) * columns;
        const float base = qn[i];
        float worst = counts[r] < capacity ? kInfinity : ds[capacity - 1];
        for (int c = 0; c < columns; ++c) {
          const float d2 = base + rn[c0 + c] - 2 * p[c];
          if (d2 < worst && !(exclude_self && c0 + c == i)) {
            InsertCandidate(d2, c0 + c, capacity, &counts[r], ds, is);
            worst = counts[r] < capacity ? kInfinity : ds[capacity - 1];
          }
        }
      }
    }
    for (int r = 0; r < rows; ++r) {
      const size_t at = static_cast<size_t>(r0 + r) * k;
      RankExactly(query,
                  reference,
                  r0 + r,
                  counts[r],
                  t.index.data() + static_cast<size_t>(r) * capacity,
                  k,
                  out->index.data() + at,
                  out->distance.data() + at,
                  &t.ranked);
    }
  });
}

void BuildGraph(const NeighbourLists& neighbours,
                int n,
                const std::vector<WeightedEdge>& extra,
                CsrGraph* graph) {
  const int k = neighbours.k;
  std::vector<int64_t>& offsets = graph->offsets;
  offsets.assign(static_cast<size_t>(n) + 1, 0);
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < k; ++c) {
      ++offsets[i + 1];
      ++offsets[neighbours.index[static_cast<size_t>(i) * k + c] + 1];
    }
  }
  for (const WeightedEdge& e : extra) {
    ++offsets[e.a + 1];
    ++offsets[e.b + 1];
  }
  for (int i = 0; i < n; ++i) offsets[i + 1] += offsets[i];
  std::vector<CsrEdge>& edges = graph->edges;
  edges.resize(offsets[n]);
  std::vector<int64_t> fill(offsets.begin(), offsets.end() - 1);
  const auto add = [&](int32_t a, int32_t b, float w) {
    edges[fill[a]++] = {b, w};
    edges[fill[b]++] = {a, w};
  };
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < k; ++c) {
      const size_t at = static_cast<size_t>(i) * k + c;
      add(i, neighbours.index[at], neighbours.distance[at]);
    }
  }
  for (const WeightedEdge& e : extra) add(e.a, e.b, e.weight);
  // Sort each row by target and drop the second copy of mutual neighbours, compacting in place
  // (the write position never passes the read position).
  int64_t write = 0;
  for (int i = 0; i < n; ++i) {
    const int64_t begin = offsets[i];
    const int64_t end = offsets[i + 1];
    std::sort(edges.begin() + begin, edges.begin() + end, [](const CsrEdge& a, const CsrEdge& b) {
      return a.to < b.to;
    });
    offsets[i] = write;
    for (int64_t e = begin; e < end; ++e) {
      if (e > begin && edges[e].to == edges[e - 1].to) continue;
      edges[write++] = edges[e];
    }
  }
  offsets[n] = write;
  edges.resize(write);
}

int LabelComponents(const CsrGraph& graph, std::vector<int32_t>* labels) {
  const int n = graph.nodes();
  labels->assign(n, -1);
  std::vector<int32_t> stack;
  int count = 0;
  for (int root = 0; root < n; ++root) {
    if ((*labels)[root] >= 0) continue;
    (*labels)[root] = count;
    stack.assign(1, root);
    while (!stack.empty()) {
      const int32_t u = stack.back();
      stack.pop_back();
      for (int64_t e = graph.offsets[u]; e < graph.offsets[u + 1]; ++e) {
        const int32_t v = graph.edges[e].to;
        if ((*labels)[v] < 0) {
          (*labels)[v] = count;
          stack.push_back(v);
        }
      }
    }
    ++count;
  }
  return count;
}

std::vector<WeightedEdge> JoiningEdges(const PointMatrix& points,
                                       const PointMatrix& centred,
                                       const std::vector<int32_t>& labels,
                                       int components,
                                       int threads) {
  const int n = static_cast<int>(points.rows());
  // The points sorted by component (stably, so each component keeps ascending indices): the
  // points of components below `a` are then the prefix [0, start[a]).
  std::vector<int32_t> sorted(n);
  for (int i = 0; i < n; ++i) sorted[i] = i;
  std::stable_sort(
      sorted.begin(), sorted.end(), [&](int32_t a, int32_t b) { return labels[a] < labels[b]; });
  std::vector<int> start(components + 1, 0);
  for (int i = 0; i < n; ++i) ++start[labels[i] + 1];
  for (int c = 0; c < components; ++c) start[c + 1] += start[c];
  RowMajorF x(n, centred.cols());
  std::vector<float> norms(n);
  for (int p = 0; p < n; ++p) {
    x.row(p) = centred.row(sorted[p]);
    norms[p] = x.row(p).squaredNorm();
  }
  // best[a·(a−1)/2 + b] for components b < a: the closest pair so far, in sorted positions.
  struct Best {
    float d2 = kInfinity;
    int32_t p = -1;
    int32_t q = -1;
  };
  std::vector<Best> best(static_cast<size_t>(components) * (components - 1) / 2);
  // One task per component: only it writes its row of `best`.
  ParallelFor(threads, components - 1, [&](int64_t task, int) {
    const int a = static_cast<int>(task) + 1;
    Best* row = best.data() + static_cast<size_t>(a) * (a - 1) / 2;
    RowMajorF products;
    for (int r0 = start[a]; r0 < start[a + 1]; r0 += kRowBlock) {
      const int rows = std::min(kRowBlock, start[a + 1] - r0);
      for (int c0 = 0; c0 < start[a]; c0 += kColumnBlock) {
        const int columns = std::min(kColumnBlock, start[a] - c0);
        products.noalias() = x.middleRows(r0, rows) * x.middleRows(c0, columns).transpose();
        for (int r = 0; r < rows; ++r) {
          for (int c = 0; c < columns; ++c) {
            const int p = r0 + r;
            const int q = c0 + c;
            const float d2 = norms[p] + norms[q] - 2 * products(r, c);
            Best& b = row[labels[sorted[q]]];
            if (d2 < b.d2 || (d2 == b.d2 && (p < b.p || (p == b.p && q < b.q)))) b = {d2, p, q};
          }
        }
      }
    }
  });
  std::vector<WeightedEdge> edges;
  edges.reserve(best.size());
  for (int a = 1; a < components; ++a) {
    for (int b = 0; b < a; ++b) {
      const Best& e = best[static_cast<size_t>(a) * (a - 1) / 2 + b];
      const int32_t i = sorted[e.p];
      const int32_t j = sorted[e.q];
      edges.push_back(
          {i, j, static_cast<float>(std::sqrt(ExactSquaredDistance(points, i, points, j)))});
    }
  }
  return edges;
}

std::vector<int32_t> BreadthFirstOrder(const CsrGraph& graph) {
  const int n = graph.nodes();
  std::vector<int32_t> order;
  order.reserve(n);
  std::vector<char> seen(n, 0);
  for (int root = 0; root < n; ++root) {
    if (seen[root]) continue;
    seen[root] = 1;
    order.push_back(root);
    for (size_t head = order.size() - 1; head < order.size(); ++head) {
      const int32_t u = order[head];
      for (int64_t e = graph.offsets[u]; e < graph.offsets[u + 1]; ++e) {
        const int32_t v = graph.edges[e].to;
        if (!seen[v]) {
          seen[v] = 1;
          order.push_back(v);
        }
      }
    }
  }
  return order;
}

void Renumber(const CsrGraph& graph, const std::vector<int32_t>& order, CsrGraph* out) {
  const int n = graph.nodes();
  std::vector<int32_t> rank(n);
  for (int i = 0; i < n; ++i) rank[order[i]] = i;
  out->offsets.resize(static_cast<size_t>(n) + 1);
  out->edges.resize(graph.edges.size());
  out->offsets[0] = 0;
  for (int i = 0; i < n; ++i) {
    const int32_t old = order[i];
    int64_t at = out->offsets[i];
    for (int64_t e = graph.offsets[old]; e < graph.offsets[old + 1]; ++e) {
      out->edges[at++] = {rank[graph.edges[e].to], graph.edges[e].weight};
    }
    std::sort(out->edges.begin() + out->offsets[i],
              out->edges.begin() + at,
              [](const CsrEdge& a, const CsrEdge& b) { return a.to < b.to; });
    out->offsets[i + 1] = at;
  }
}

}  // namespace efase::database::isomap_internal
