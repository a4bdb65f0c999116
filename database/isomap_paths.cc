// Shortest paths in the neighbour graph: most of the run time of the exact Isomap.
//
// Dijkstra's algorithm from a group of nearby sources at once: each node holds one tentative
// distance per source ("lanes", 16 floats = one cache line), an edge relaxes all of them in a
// few vector instructions, and one queue orders the nodes for the whole group. The order is
// exact for one lane only, so the search is label-correcting: a node that improves in any lane
// after it was scanned goes back into the queue, and the result is exact (every distance the
// minimum over paths, as Dijkstra's). The queue's cost is shared by the group as long as a node
// is scanned about once per group, which depends on how close the sources are and on the key:
//  - dense sources (the exact Isomap: every node a source, groups of 16 neighbouring nodes):
//    key = the smallest lane; measured 1.03 scans per node per group at n = 8,000, 4× faster
//    than one source at a time;
//  - sparse sources (landmarks, ~10× farther apart): the smallest-lane key rescans a node for
//    every lane whose wave arrives later (10 scans per node per group of 16), so there the key
//    is the smallest lane that improved since the node's last scan (each lane's wave then keeps
//    its own order) and groups have 8 lanes: 4.8 scans per node per group, 3.4× faster than
//    the dense settings on 2,000 landmarks of 20,000 nodes.

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <new>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__)
#include <immintrin.h>  // the AVX2 variants (EFASE_ISOMAP_X86_DISPATCH)
#endif

#include "base/check.h"
#include "database/isomap_internal.h"

namespace efase::database::isomap_internal {
namespace {

constexpr float kInfinity = std::numeric_limits<float>::infinity();
// Nodes a grouping search visits before it fills the group with the next sources in order.
constexpr int kGroupSearchLimit = 1024;

// A 4-ary min-heap of nodes keyed by float, with decrease-key (pos[node] = slot, −1 = absent).
// The hot paths work on local copies of the pointers and the size: stores to the int32 slots
// could otherwise alias the members and force reloads.
class NodeHeap {
 public:
  void Reset(int n) {
    keys_.resize(n);
    nodes_.resize(n);
    slots_.assign(n, -1);
    size_ = 0;
  }
  bool empty() const { return size_ == 0; }
  // Inserts `v` with `key`, or lowers its key when it is queued with a higher one.
  void PushOrDecrease(int32_t v, float key) {
    const int32_t slot = slots_[v];
    if (slot < 0) {
      Up(size_++, key, v);
    } else if (key < keys_[slot]) {
      Up(slot, key, v);
    }
  }
  int32_t Pop() {
    const int32_t top = nodes_[0];
    slots_[top] = -1;
    const int32_t size = --size_;
    if (size > 0) Down(keys_[size], nodes_[size], size);
    return top;
  }

 private:
  void Up(int32_t i, float key, int32_t v) {
    float* const keys = keys_.data();
    int32_t* const nodes = nodes_.data();
    int32_t* const slots = slots_.data();
    while (i > 0) {
      const int32_t parent = (i - 1) >> 2;
      if (keys[parent] <= key) break;
      keys[i] = keys[parent];
      nodes[i] = nodes[parent];
      slots[nodes[i]] = i;
      i = parent;
    }
    keys[i] = key;
    nodes[i] = v;
    slots[v] = i;
  }
  void Down(float key, int32_t v, int32_t size) {
    float* const keys = keys_.data();
    int32_t* const nodes = nodes_.data();
    int32_t* const slots = slots_.data();
    int32_t i = 0;
    for (;;) {
      const int32_t first = 4 * i + 1;
      if (first >= size) break;
      int32_t child = first;
      float smallest = keys[first];
      const int32_t last = std::min(first + 4, size);
      for (int32_t c = first + 1; c < last; ++c) {
        if (keys[c] < smallest) {
          smallest = keys[c];
          child = c;
        }
      }
      if (smallest >= key) break;
      keys[i] = smallest;
      nodes[i] = nodes[child];
      slots[nodes[i]] = i;
      i = child;
    }
    keys[i] = key;
    nodes[i] = v;
    slots[v] = i;
  }
  std::vector<float> keys_;
  std::vector<int32_t> nodes_;
  std::vector<int32_t> slots_;
  int32_t size_ = 0;
};

// One tentative distance per source of a group.
template <int kWidth>
struct alignas(4 * kWidth) Lanes {
  static_assert(kWidth % 4 == 0, "lanes come in vectors of four");
  float d[kWidth];
};

// dv = min(dv, du + w) in every lane. Returns whether any lane decreased, and then in *key the
// node's queue key: with kImprovedKey the smallest lane that decreased, else the smallest lane.
template <int kWidth, bool kImprovedKey>
inline bool Relax(const Lanes<kWidth>& du, float w, Lanes<kWidth>* dv, float* key) {
#if defined(__SSE2__)
  const __m128 weight = _mm_set1_ps(w);
  const __m128 infinity = _mm_set1_ps(kInfinity);
  int decreased = 0;
  __m128 smallest = infinity;
  for (int q = 0; q < kWidth; q += 4) {
    const __m128 candidate = _mm_add_ps(_mm_load_ps(du.d + q), weight);
    const __m128 old = _mm_load_ps(dv->d + q);
    const __m128 lower = _mm_cmplt_ps(candidate, old);
    decreased |= _mm_movemask_ps(lower);
    const __m128 updated = _mm_min_ps(candidate, old);
    _mm_store_ps(dv->d + q, updated);
    if constexpr (kImprovedKey) {
      const __m128 improved =
          _mm_or_ps(_mm_and_ps(lower, candidate), _mm_andnot_ps(lower, infinity));
      smallest = _mm_min_ps(smallest, improved);
    } else {
      smallest = _mm_min_ps(smallest, updated);
    }
  }
  if (decreased == 0) return false;
  smallest = _mm_min_ps(smallest, _mm_shuffle_ps(smallest, smallest, _MM_SHUFFLE(1, 0, 3, 2)));
  smallest = _mm_min_ps(smallest, _mm_shuffle_ps(smallest, smallest, _MM_SHUFFLE(2, 3, 0, 1)));
  *key = _mm_cvtss_f32(smallest);
  return true;
#else
  bool decreased = false;
  float smallest = kInfinity;
  for (int j = 0; j < kWidth; ++j) {
    const float candidate = du.d[j] + w;
    const bool lower = candidate < dv->d[j];
    if (lower) dv->d[j] = candidate;
    decreased |= lower;
    if (!kImprovedKey || lower) smallest = std::min(smallest, dv->d[j]);
  }
  *key = smallest;
  return decreased;
#endif
}

#if EFASE_ISOMAP_X86_DISPATCH
// Relax with 256-bit vectors, for processors that have them (chosen at run time).
template <int kWidth, bool kImprovedKey>
__attribute__((target("avx2"))) inline bool RelaxAvx2(const Lanes<kWidth>& du,
                                                      float w,
                                                      Lanes<kWidth>* dv,
                                                      float* key) {
  static_assert(kWidth % 8 == 0, "lanes come in vectors of eight");
  const __m256 weight = _mm256_set1_ps(w);
  const __m256 infinity = _mm256_set1_ps(kInfinity);
  int decreased = 0;
  __m256 smallest = infinity;
  for (int q = 0; q < kWidth; q += 8) {
    const __m256 candidate = _mm256_add_ps(_mm256_load_ps(du.d + q), weight);
    const __m256 old = _mm256_load_ps(dv->d + q);
    const __m256 lower = _mm256_cmp_ps(candidate, old, _CMP_LT_OQ);
    decreased |= _mm256_movemask_ps(lower);
    const __m256 updated = _mm256_min_ps(candidate, old);
    _mm256_store_ps(dv->d + q, updated);
    smallest = _mm256_min_ps(smallest,
                             kImprovedKey ? _mm256_blendv_ps(infinity, candidate, lower) : updated);
  }
  if (decreased == 0) return false;
  __m128 half = _mm_min_ps(_mm256_castps256_ps128(smallest), _mm256_extractf128_ps(smallest, 1));
  half = _mm_min_ps(half, _mm_shuffle_ps(half, half, _MM_SHUFFLE(1, 0, 3, 2)));
  half = _mm_min_ps(half, _mm_shuffle_ps(half, half, _MM_SHUFFLE(2, 3, 0, 1)));
  *key = _mm_cvtss_f32(half);
  return true;
}
#endif

}  // namespace

struct PathScratch {
  ~PathScratch() { std::free(lanes); }
  // Room for n nodes' lanes of width kWidth, 64-byte aligned.
  template <int kWidth>
  Lanes<kWidth>* Reserve(int n) {
    const size_t needed = sizeof(Lanes<kWidth>) * static_cast<size_t>(n);
    if (needed > bytes) {
      std::free(lanes);
      bytes = (needed + 63) / 64 * 64;
      lanes = std::aligned_alloc(64, bytes);
      if (lanes == nullptr) throw std::bad_alloc();
    }
    return static_cast<Lanes<kWidth>*>(lanes);
  }
  void* lanes = nullptr;
  size_t bytes = 0;
  NodeHeap heap;
};

void PathScratchDeleter::operator()(PathScratch* p) const { delete p; }

namespace {

// Groups of up to `width` rows whose sources are close in the graph: a breadth-first search
// from the first ungrouped source collects the ungrouped sources it meets.
std::vector<std::vector<int32_t>> GroupSources(const CsrGraph& graph,
                                               const std::vector<int32_t>& sources,
                                               size_t width) {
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
    for (size_t head = 0; head < queue.size() && group.size() < width &&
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
    for (size_t r = next; r < sources.size() && group.size() < width; ++r) {
      if (!grouped[r]) {
        grouped[r] = 1;
        group.push_back(static_cast<int32_t>(r));
      }
    }
    groups.push_back(std::move(group));
  }
  return groups;
}

// A group's search state at the start: every lane unreached but its source, the sources queued.
template <int kWidth>
Lanes<kWidth>* StartGroup(int n,
                          const std::vector<int32_t>& sources,
                          const std::vector<int32_t>& group,
                          PathScratch* scratch) {
  Lanes<kWidth>* dist = scratch->Reserve<kWidth>(n);
  Lanes<kWidth> unreached;
  std::fill(unreached.d, unreached.d + kWidth, kInfinity);
  std::fill(dist, dist + n, unreached);
  scratch->heap.Reset(n);
  for (size_t j = 0; j < group.size(); ++j) dist[sources[group[j]]].d[j] = 0;
  for (const int32_t r : group) scratch->heap.PushOrDecrease(sources[r], 0);
  return dist;
}

// The group's rows of squared distances, node by node: one cache line in, a float to each row.
template <int kWidth>
void WriteRows(const Lanes<kWidth>* dist, int n, const std::vector<int32_t>& group, float* rows) {
  float* out[kWidth];
  for (size_t j = 0; j < group.size(); ++j) out[j] = rows + static_cast<size_t>(group[j]) * n;
  for (int v = 0; v < n; ++v) {
    for (size_t j = 0; j < group.size(); ++j) out[j][v] = dist[v].d[j] * dist[v].d[j];
  }
}

// The searches from one group of sources; writes their rows of squared distances.
template <int kWidth, bool kImprovedKey>
void SearchGroup(const CsrGraph& graph,
                 const std::vector<int32_t>& sources,
                 const std::vector<int32_t>& group,
                 PathScratch* scratch,
                 float* rows) {
  const int n = graph.nodes();
  Lanes<kWidth>* dist = StartGroup<kWidth>(n, sources, group, scratch);
  const int64_t* offsets = graph.offsets.data();
  const CsrEdge* edges = graph.edges.data();
  NodeHeap& heap = scratch->heap;
  while (!heap.empty()) {
    const int32_t u = heap.Pop();
    const Lanes<kWidth> du = dist[u];
    const CsrEdge* const end = edges + offsets[u + 1];
    for (const CsrEdge* e = edges + offsets[u]; e != end; ++e) {
      float key;
      if (Relax<kWidth, kImprovedKey>(du, e->weight, &dist[e->to], &key)) {
        heap.PushOrDecrease(e->to, key);
      }
    }
  }
  WriteRows<kWidth>(dist, n, group, rows);
}

#if EFASE_ISOMAP_X86_DISPATCH
// SearchGroup compiled for 256-bit vectors (12 % faster at n = 8,000); the same loop.
template <int kWidth, bool kImprovedKey>
__attribute__((target("avx2"))) void SearchGroupAvx2(const CsrGraph& graph,
                                                     const std::vector<int32_t>& sources,
                                                     const std::vector<int32_t>& group,
                                                     PathScratch* scratch,
                                                     float* rows) {
  const int n = graph.nodes();
  Lanes<kWidth>* dist = StartGroup<kWidth>(n, sources, group, scratch);
  const int64_t* offsets = graph.offsets.data();
  const CsrEdge* edges = graph.edges.data();
  NodeHeap& heap = scratch->heap;
  while (!heap.empty()) {
    const int32_t u = heap.Pop();
    const Lanes<kWidth> du = dist[u];
    const CsrEdge* const end = edges + offsets[u + 1];
    for (const CsrEdge* e = edges + offsets[u]; e != end; ++e) {
      float key;
      if (RelaxAvx2<kWidth, kImprovedKey>(du, e->weight, &dist[e->to], &key)) {
        heap.PushOrDecrease(e->to, key);
      }
    }
  }
  WriteRows<kWidth>(dist, n, group, rows);
}
#endif

// One group's search with the given lanes and key, on the widest vectors the processor has.
template <int kWidth, bool kImprovedKey>
void Search(const CsrGraph& graph,
            const std::vector<int32_t>& sources,
            const std::vector<int32_t>& group,
            PathScratch* scratch,
            float* rows) {
#if EFASE_ISOMAP_X86_DISPATCH
  if (HasAvx2Fma()) {
    SearchGroupAvx2<kWidth, kImprovedKey>(graph, sources, group, scratch, rows);
    return;
  }
#endif
  SearchGroup<kWidth, kImprovedKey>(graph, sources, group, scratch, rows);
}

}  // namespace

void SquaredGeodesics(const CsrGraph& graph,
                      const std::vector<int32_t>& sources,
                      int threads,
                      std::vector<PathScratchPtr>* scratch,
                      float* rows) {
  const bool dense = 2 * sources.size() >= static_cast<size_t>(graph.nodes());
  const std::vector<std::vector<int32_t>> groups = GroupSources(graph, sources, dense ? 16 : 8);
  const int workers = std::max(threads, 1);
  while (static_cast<int>(scratch->size()) < workers) scratch->emplace_back(new PathScratch);
  ParallelFor(workers, static_cast<int64_t>(groups.size()), [&](int64_t g, int thread) {
    PathScratch* mine = (*scratch)[thread].get();
    if (dense) {
      Search<16, false>(graph, sources, groups[g], mine, rows);
    } else {
      Search<8, true>(graph, sources, groups[g], mine, rows);
    }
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
