#pragma once

// Internals of Isomap shared by its parts: isomap.cc (the pipeline, threads, memory),
// isomap_neighbours.cc (k nearest neighbours), isomap_graph.cc (the graph and its components),
// isomap_paths.cc (shortest paths), isomap_mds.cc (classical MDS) and isomap_tools.cc. Not part
// of the module's interface: include it from those files only.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "database/isomap.h"

// x86-64 builds compile the hot loops twice, for the baseline and for AVX2 + FMA, and pick one
// at run time (the build's flags stay portable).
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define EFASE_ISOMAP_X86_DISPATCH 1
#else
#define EFASE_ISOMAP_X86_DISPATCH 0
#endif

namespace efase::database::isomap_internal {

// Whether this processor runs AVX2 and FMA instructions (false off x86-64).
bool HasAvx2Fma();

// Runs body(task, thread) for every task in [0, tasks) on up to `threads` threads (thread in
// [0, threads)), handing tasks out in order as threads become free. Rethrows the first exception
// a task threw after all threads have stopped. Each task must write only its own outputs.
void ParallelFor(int threads, int64_t tasks, const std::function<void(int64_t, int)>& body);

// A large float array that keeps its pages between uses: memory mapped with transparent huge
// pages where the system offers them (first touch of fresh memory is slow on virtual machines:
// one fault per 2 MiB instead of one per 4 KiB). Grows only; contents are unspecified after
// Reserve.
class HugeFloatArray {
 public:
  HugeFloatArray() = default;
  ~HugeFloatArray();
  HugeFloatArray(const HugeFloatArray&) = delete;
  HugeFloatArray& operator=(const HugeFloatArray&) = delete;
  // At least `count` floats, 64-byte aligned.
  float* Reserve(size_t count);

 private:
  void Release();
  void* data_ = nullptr;
  size_t bytes_ = 0;
};

// `points` less `mean`, augmented for the product expansion: query rows [x, 1, |x|²] against
// reference rows [−2 y, |y|², 1] multiply to |x|² + |y|² − 2 x·y, the squared distance.
void Augment(const PointMatrix& points,
             const Eigen::RowVectorXd& mean,
             bool query,
             Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>* out);

// The column means of `points`, accumulated in double.
Eigen::RowVectorXd ColumnMeans(const PointMatrix& points);

// |a_i − b_j|² in double.
double ExactSquaredDistance(const PointMatrix& a,
                            Eigen::Index i,
                            const PointMatrix& b,
                            Eigen::Index j);

// The k nearest neighbours of each query point: row i holds indices and Euclidean distances
// in rows [i·k, i·k + k), nearest first, ties by lower index.
struct NeighbourLists {
  int k = 0;
  std::vector<int32_t> index;
  std::vector<float> distance;
};

// Scratch memory for NearestNeighbours: centred copies augmented for the product expansion,
// and per thread a block of products and the candidate lists.
struct KnnScratch {
  using Matrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Matrix query;
  Matrix reference;
  struct Thread {
    Matrix products;
    std::vector<float> d2;
    std::vector<int32_t> index;
    std::vector<int> counts;
    std::vector<std::pair<double, int32_t>> ranked;
  };
  std::vector<Thread> threads;
};

// The `k` nearest reference points of every query point (brute force: squared distances from
// the expansion |q|² + |r|² − 2 q·r as blocked float matrix products, the nearest candidates
// then re-ranked on exact distances). With exclude_self, query and reference are the same
// matrix and a point is not its own neighbour. k ≤ reference rows (− 1 with exclude_self).
void NearestNeighbours(const PointMatrix& query,
                       const PointMatrix& reference,
                       int k,
                       bool exclude_self,
                       int threads,
                       KnnScratch* scratch,
                       NeighbourLists* out);

struct CsrEdge {
  int32_t to;
  float weight;  // Euclidean distance, the points' units
};

// An undirected weighted graph in compressed sparse rows: node i's edges are
// edges[offsets[i] .. offsets[i + 1]), sorted by target.
struct CsrGraph {
  std::vector<int64_t> offsets;
  std::vector<CsrEdge> edges;
  int nodes() const { return static_cast<int>(offsets.size()) - 1; }
};

// An edge between two nodes, each way.
struct WeightedEdge {
  int32_t a;
  int32_t b;
  float weight;
};

// The symmetric k-nearest-neighbour graph: an edge wherever one point is among the other's
// neighbours (scikit-learn's kneighbors_graph read with directed=False), plus `extra` edges.
void BuildGraph(const NeighbourLists& neighbours,
                int n,
                const std::vector<WeightedEdge>& extra,
                CsrGraph* graph);

// Connected-component labels, numbered in order of each component's lowest node (as SciPy's
// connected_components numbers them). Returns the component count.
int LabelComponents(const CsrGraph& graph, std::vector<int32_t>* labels);

// scikit-learn's _fix_connected_components (1.2): for every pair of components, the shortest
// Euclidean edge between them (ties to the lowest index of the higher-numbered component, then
// of the lower-numbered one).
std::vector<WeightedEdge> JoiningEdges(const PointMatrix& points,
                                       const std::vector<int32_t>& labels,
                                       int components,
                                       int threads);

// The nodes in breadth-first order from node 0 (then from the lowest unvisited node): nodes that
// are close in the graph get close numbers, which keeps the shortest-path searches in cache.
// order[new] = old.
std::vector<int32_t> BreadthFirstOrder(const CsrGraph& graph);

// The graph renumbered: node order[i] becomes node i.
void Renumber(const CsrGraph& graph, const std::vector<int32_t>& order, CsrGraph* out);

// One thread's scratch memory for the shortest-path searches (see isomap_paths.cc).
struct PathScratch;
struct PathScratchDeleter {
  void operator()(PathScratch* p) const;
};
using PathScratchPtr = std::unique_ptr<PathScratch, PathScratchDeleter>;

// Squared shortest-path distances from each of `sources` to every node: row r of `rows`
// (stride graph.nodes() floats) receives those of sources[r]; sources are distinct. The graph
// must be connected with finite, non-negative weights. Exact; multi-threaded over groups of
// nearby sources searched together (see isomap_paths.cc); each thread writes its own rows.
void SquaredGeodesics(const CsrGraph& graph,
                      const std::vector<int32_t>& sources,
                      int threads,
                      std::vector<PathScratchPtr>* scratch,
                      float* rows);

// Farthest-point (max-min) landmarks in graph distance: the first is `first`, each next one the
// node farthest from those chosen so far (ties to the lower node). count ≤ graph.nodes().
std::vector<int32_t> MaxMinLandmarks(const CsrGraph& graph, int count, int32_t first);

// Classical MDS's two leading eigenpairs.
struct TopEigenpairs {
  double values[2] = {0, 0};                         // largest first
  Eigen::Matrix<double, Eigen::Dynamic, 2> vectors;  // m × 2, orthonormal, orthogonal to 1
  int products = 0;  // passes over the matrix (0 for the dense solver)
};

// Scratch memory for the iterative eigensolver.
struct MdsScratch {
  Eigen::MatrixXd basis;
  Eigen::MatrixXd image;
  Eigen::MatrixXf block_in;
  Eigen::MatrixXf block_out;
};

// The two algebraically largest eigenpairs of B = −½ J S J, J the centring matrix, for the
// m × m float matrix S (row-major, stride m) of squared distances. Dense for small m, else block
// Lanczos with thick restarts on S (never forming B).
TopEigenpairs CentredTopEigenpairs(
    const float* s, int m, int threads, uint64_t seed, MdsScratch* scratch);

}  // namespace efase::database::isomap_internal

namespace efase::database {

// The workspace's buffers (see IsomapWorkspace): all grow only.
struct IsomapWorkspace::Buffers {
  isomap_internal::HugeFloatArray distances;  // exact: n × n; landmark: landmarks × n
  std::vector<float> landmark_distances;      // landmarks × landmarks
  isomap_internal::KnnScratch knn;
  isomap_internal::NeighbourLists neighbours;
  isomap_internal::CsrGraph graph;
  isomap_internal::CsrGraph ordered_graph;
  std::vector<int32_t> labels;
  std::vector<isomap_internal::PathScratchPtr> paths;
  isomap_internal::MdsScratch mds;
};

}  // namespace efase::database
