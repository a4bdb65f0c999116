// The neighbour graph of Isomap: the symmetric graph of the neighbour lists, its connected
// components and the edges scikit-learn adds to join them, and a cache-friendly numbering of
// its nodes.

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "base/check.h"
#include "database/isomap_internal.h"

namespace efase::database::isomap_internal {
namespace {

using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Rows and columns per block of products in JoiningEdges.
constexpr int kRowBlock = 128;
constexpr int kColumnBlock = 512;

constexpr float kInfinity = std::numeric_limits<float>::infinity();

}  // namespace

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
  PointMatrix ordered(n, points.cols());
  for (int p = 0; p < n; ++p) ordered.row(p) = points.row(sorted[p]);
  const Eigen::RowVectorXd mean = ColumnMeans(points);
  RowMajorF xq;
  RowMajorF xr;
  Augment(ordered, mean, /*query=*/true, &xq);
  Augment(ordered, mean, /*query=*/false, &xr);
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
        products.noalias() = xq.middleRows(r0, rows) * xr.middleRows(c0, columns).transpose();
        for (int r = 0; r < rows; ++r) {
          for (int c = 0; c < columns; ++c) {
            const int p = r0 + r;
            const int q = c0 + c;
            const float d2 = products(r, c);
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
