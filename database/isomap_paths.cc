// Shortest paths in the neighbour graph: all the run time of the exact Isomap but the MDS.
//
// Dijkstra's algorithm from sixteen nearby sources at once: each node holds sixteen tentative
// distances (one cache line), an edge relaxes all of them in a few vector instructions, and the
// queue orders nodes by the smallest of their sixteen. The order is exact for one source only,
// so the search is label-correcting: a node that improves in any lane after it was scanned goes
// back into the queue. Sources grouped by graph proximity have nearly the same wavefront, and a
// node is scanned about once per group (1.0–1.5 times measured), so the queue's cost is shared by
// sixteen searches. The result is exact: every distance is the minimum over paths, as in
// Dijkstra's algorithm.

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <new>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "base/check.h"
#include "database/isomap_internal.h"

namespace efase::database::isomap_internal {
namespace {

constexpr float kInfinity = std::numeric_limits<float>::infinity();
constexpr int kLanes = 16;
// Nodes a grouping search visits before it fills the group with the next sources in order.
constexpr int kGroupSearchLimit = 1024;

// A 4-ary min-heap of nodes keyed by float, with decrease-key (pos[node] = slot, −1 = absent).
class NodeHeap {
 public:
  void Reset(int n) {
    key_.resize(n);
    node_.resize(n);
    pos_.assign(n, -1);
    size_ = 0;
  }
  bool empty() const { return size_ == 0; }
  // Inserts `v` with `key`, or lowers its key when it is queued with a higher one.
  void PushOrDecrease(int32_t v, float key) {
    const int32_t p = pos_[v];
    if (p < 0) {
      Up(size_++, key, v);
    } else if (key < key_[p]) {
      Up(p, key, v);
    }
  }
  int32_t Pop() {
    const int32_t top = node_[0];
    pos_[top] = -1;
    if (--size_ > 0) Down(key_[size_], node_[size_]);
    return top;
  }

 private:
  void Up(int32_t i, float key, int32_t v) {
    while (i > 0) {
      const int32_t parent = (i - 1) >> 2;
      if (key_[parent] <= key) break;
      Place(i, key_[parent], node_[parent]);
      i = parent;
    }
    Place(i, key, v);
  }
  void Down(float key, int32_t v) {
    int32_t i = 0;
    for (;;) {
      const int32_t first = 4 * i + 1;
      if (first >= size_) break;
      const int32_t last = std::min(first + 4, size_);
      int32_t child = first;
      for (int32_t c = first + 1; c < last; ++c) {
        if (key_[c] < key_[child]) child = c;
      }
      if (key_[child] >= key) break;
      Place(i, key_[child], node_[child]);
      i = child;
    }
    Place(i, key, v);
  }
  void Place(int32_t i, float key, int32_t v) {
    key_[i] = key;
    node_[i] = v;
    pos_[v] = i;
  }
  std::vector<float> key_;
  std::vector<int32_t> node_;
  std::vector<int32_t> pos_;
  int32_t size_ = 0;
};

struct alignas(64) Lanes {
  float d[kLanes];
};

// dv = min(dv, du + w) in every lane. Returns whether any lane decreased, and then in *key the
// smallest lane of the new dv (the node's queue key).
inline bool Relax(const Lanes& du, float w, Lanes* dv, float* key) {
#if defined(__SSE2__)
  const __m128 weight = _mm_set1_ps(w);
  int decreased = 0;
  __m128 smallest = _mm_set1_ps(kInfinity);
  for (int q = 0; q < kLanes; q += 4) {
    const __m128 candidate = _mm_add_ps(_mm_load_ps(du.d + q), weight);
    const __m128 old = _mm_load_ps(dv->d + q);
    decreased |= _mm_movemask_ps(_mm_cmplt_ps(candidate, old));
    const __m128 updated = _mm_min_ps(candidate, old);
    _mm_store_ps(dv->d + q, updated);
    smallest = _mm_min_ps(smallest, updated);
  }
  if (decreased == 0) return false;
  smallest = _mm_min_ps(smallest, _mm_shuffle_ps(smallest, smallest, _MM_SHUFFLE(1, 0, 3, 2)));
  smallest = _mm_min_ps(smallest, _mm_shuffle_ps(smallest, smallest, _MM_SHUFFLE(2, 3, 0, 1)));
  *key = _mm_cvtss_f32(smallest);
  return true;
#else
  bool decreased = false;
  float smallest = kInfinity;
  for (int j = 0; j < kLanes; ++j) {
    const float candidate = du.d[j] + w;
    if (candidate < dv->d[j]) {
      dv->d[j] = candidate;
      decreased = true;
    }
    smallest = std::min(smallest, dv->d[j]);
  }
  *key = smallest;
  return decreased;
#endif
}

}  // namespace

struct PathScratch {
  ~PathScratch() { std::free(lanes); }
  Lanes* Reserve(int n) {
    if (n > capacity) {
      std::free(lanes);
      lanes = static_cast<Lanes*>(std::aligned_alloc(alignof(Lanes), sizeof(Lanes) * n));
      if (lanes == nullptr) throw std::bad_alloc();
      capacity = n;
    }
    return lanes;
  }
  Lanes* lanes = nullptr;
  int capacity = 0;
  NodeHeap heap;
};

void PathScratchDeleter::operator()(PathScratch* p) const { delete p; }

namespace {

// Groups of up to kLanes rows whose sources are close in the graph: a breadth-first search from
// the first ungrouped source collects the ungrouped sources it meets.
std::vector<std::vector<int32_t>> GroupSources(const CsrGraph& graph,
                                               const std::vector<int32_t>& sources) {
  const int n = graph.nodes();
  std::vector<int32_t> row_of(n, -1);
  for (size_t r = 0; r < sources.size(); ++r) {
    EFASE_CHECK(row_of[sources[r]] < 0) << "source " << sources[r] << " repeated";
    row_of[sources[r]] = static_cast<int32_t>(r);
  }
  std::vector<char> grouped(sources.size(), 0);
  std::vector<int32_t> stamp(n, -1);
  std::vector<int32_t> queue;
  std::vector<std::vector<int32_t>> groups;
  size_t next = 0;  // rows before it are grouped
  while (true) {
    while (next < sources.size() && grouped[next]) ++next;
    if (next == sources.size()) break;
    const int32_t id = static_cast<int32_t>(groups.size());
    std::vector<int32_t> group;
    queue.assign(1, sources[next]);
    stamp[sources[next]] = id;
    for (size_t head = 0; head < queue.size() && group.size() < kLanes &&
                          head < static_cast<size_t>(kGroupSearchLimit);
         ++head) {
      const int32_t u = queue[head];
      if (row_of[u] >= 0 && !grouped[row_of[u]]) {
        grouped[row_of[u]] = 1;
        group.push_back(row_of[u]);
      }
      for (int64_t e = graph.offsets[u]; e < graph.offsets[u + 1]; ++e) {
        const int32_t v = graph.edges[e].to;
        if (stamp[v] != id) {
          stamp[v] = id;
          queue.push_back(v);
        }
      }
    }
    for (size_t r = next; r < sources.size() && group.size() < kLanes; ++r) {
      if (!grouped[r]) {
        grouped[r] = 1;
        group.push_back(static_cast<int32_t>(r));
      }
    }
    groups.push_back(std::move(group));
  }
  return groups;
}

// The searches from one group of sources; writes their rows of squared distances.
void SearchGroup(const CsrGraph& graph,
                 const std::vector<int32_t>& sources,
                 const std::vector<int32_t>& group,
                 PathScratch* scratch,
                 float* rows) {
  const int n = graph.nodes();
  Lanes* dist = scratch->Reserve(n);
  std::fill(dist,
            dist + n,
            Lanes{{kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity,
                   kInfinity}});
  NodeHeap& heap = scratch->heap;
  heap.Reset(n);
  for (size_t j = 0; j < group.size(); ++j) dist[sources[group[j]]].d[j] = 0;
  for (const int32_t r : group) heap.PushOrDecrease(sources[r], 0);
  const int64_t* offsets = graph.offsets.data();
  const CsrEdge* edges = graph.edges.data();
  while (!heap.empty()) {
    const int32_t u = heap.Pop();
    const Lanes du = dist[u];
    const CsrEdge* const end = edges + offsets[u + 1];
    for (const CsrEdge* e = edges + offsets[u]; e != end; ++e) {
      const int32_t v = e->to;
      float key;
      if (Relax(du, e->weight, &dist[v], &key)) heap.PushOrDecrease(v, key);
    }
  }
  // Node by node: one cache line in, one float out to each row.
  float* out[kLanes];
  for (size_t j = 0; j < group.size(); ++j) out[j] = rows + static_cast<size_t>(group[j]) * n;
  for (int v = 0; v < n; ++v) {
    for (size_t j = 0; j < group.size(); ++j) out[j][v] = dist[v].d[j] * dist[v].d[j];
  }
}

}  // namespace

void SquaredGeodesics(const CsrGraph& graph,
                      const std::vector<int32_t>& sources,
                      int threads,
                      std::vector<PathScratchPtr>* scratch,
                      float* rows) {
  const std::vector<std::vector<int32_t>> groups = GroupSources(graph, sources);
  const int workers = std::max(threads, 1);
  while (static_cast<int>(scratch->size()) < workers) scratch->emplace_back(new PathScratch);
  ParallelFor(workers, static_cast<int64_t>(groups.size()), [&](int64_t g, int thread) {
    SearchGroup(graph, sources, groups[g], (*scratch)[thread].get(), rows);
  });
}

std::vector<int32_t> MaxMinLandmarks(const CsrGraph& graph, int count, int32_t first) {
  const int n = graph.nodes();
  EFASE_CHECK(count >= 1 && count <= n) << "count " << count << " of " << n << " nodes";
  // nearest[v]: graph distance from v to the nearest landmark so far. Adding a landmark lowers
  // it only inside the new landmark's cell, and a search pruned at nodes it cannot improve is
  // exact there (nearest is 1-Lipschitz along edges), so each search is about n / t nodes.
  std::vector<float> nearest(n, kInfinity);
  std::vector<char> chosen(n, 0);
  std::vector<int32_t> landmarks;
  landmarks.reserve(count);
  NodeHeap heap;
  heap.Reset(n);
  int32_t next = first;
  for (int t = 0; t < count; ++t) {
    landmarks.push_back(next);
    chosen[next] = 1;
    nearest[next] = 0;
    heap.PushOrDecrease(next, 0);
    while (!heap.empty()) {
      const int32_t u = heap.Pop();
      const float du = nearest[u];
      for (int64_t e = graph.offsets[u]; e < graph.offsets[u + 1]; ++e) {
        const int32_t v = graph.edges[e].to;
        const float candidate = du + graph.edges[e].weight;
        if (candidate < nearest[v]) {
          nearest[v] = candidate;
          heap.PushOrDecrease(v, candidate);
        }
      }
    }
    next = -1;
    for (int v = 0; v < n; ++v) {
      if (!chosen[v] && (next < 0 || nearest[v] > nearest[next])) next = v;
    }
    if (next < 0) break;
  }
  return landmarks;
}

}  // namespace efase::database::isomap_internal
