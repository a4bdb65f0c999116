#include "database/isomap.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include <Eigen/Dense>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "base/check.h"
#include "base/names.h"
#include "database/isomap_internal.h"

// Isomap put together from its parts, split by concern: isomap_graph.cc builds the neighbour
// graph, isomap_paths.cc runs the shortest paths, isomap_mds.cc the eigensolver, and
// isomap_tools.cc holds the small tools (Procrustes, placing new points, neighbour accuracy).

namespace efase::database {

namespace {
constexpr Named<IsomapMethod> kIsomapMethods[] = {{IsomapMethod::kExact, "exact"},
                                                  {IsomapMethod::kLandmark, "landmark"}};
}  // namespace

std::string_view IsomapMethodName(IsomapMethod method) { return NameIn(kIsomapMethods, method); }
Result<IsomapMethod> ParseIsomapMethod(std::string_view name) {
  return ParseIn(kIsomapMethods, name, "Isomap method");
}
namespace {

using isomap_internal::CsrGraph;
using isomap_internal::TopEigenpairs;

int ThreadCount(int requested) {
  if (requested > 0) return requested;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

Status OptionError(const char* field, long long value, const std::string& constraint) {
  return Status::Error("IsomapOptions." + std::string(field) + " = " + std::to_string(value) +
                       ": " + constraint);
}

// The first non-finite coordinate, as an error.
Status CheckFinite(const PointMatrix& points) {
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    for (Eigen::Index c = 0; c < points.cols(); ++c) {
      if (!std::isfinite(points(i, c))) {
        std::ostringstream message;
        message << "point " << i << ", coordinate " << c << " is " << points(i, c)
                << ": Isomap needs finite coordinates (a frame with a missing marker?)";
        return Status::Error(message.str());
      }
    }
  }
  return Status::Ok();
}

// sqrt of an MDS eigenvalue; 0 for the non-positive ones (no Euclidean axis there).
double AxisScale(double eigenvalue) { return eigenvalue > 0 ? std::sqrt(eigenvalue) : 0; }

// The neighbour graph of `points`, joined like scikit-learn's when it falls apart, renumbered
// in breadth-first order into buffers->ordered_graph. Returns the order (order[new] = old).
std::vector<int32_t> NeighbourGraph(const PointMatrix& points,
                                    int k,
                                    int threads,
                                    IsomapWorkspace::Buffers* buffers,
                                    IsomapSummary* summary) {
  const int n = static_cast<int>(points.rows());
  isomap_internal::NearestNeighbours(
      points, points, k, /*exclude_self=*/true, threads, &buffers->knn, &buffers->neighbours);
  isomap_internal::BuildGraph(buffers->neighbours, n, {}, &buffers->graph);
  summary->components = isomap_internal::LabelComponents(buffers->graph, &buffers->labels);
  if (summary->components > 1) {
    const std::vector<isomap_internal::WeightedEdge> joining =
        isomap_internal::JoiningEdges(points, buffers->labels, summary->components, threads);
    isomap_internal::BuildGraph(buffers->neighbours, n, joining, &buffers->graph);
    summary->joined_edges = static_cast<int>(joining.size());
  }
  std::vector<int32_t> order = isomap_internal::BreadthFirstOrder(buffers->graph);
  isomap_internal::Renumber(buffers->graph, order, &buffers->ordered_graph);
  return order;
}

// Exact Isomap on the renumbered graph: all-pairs squared geodesics, then MDS.
Embedding ExactEmbedding(const CsrGraph& graph,
                         const IsomapOptions& options,
                         int threads,
                         IsomapWorkspace::Buffers* buffers,
                         IsomapSummary* summary) {
  const int n = graph.nodes();
  float* rows = buffers->distances.Reserve(static_cast<size_t>(n) * n);
  std::vector<int32_t> sources(n);
  for (int i = 0; i < n; ++i) sources[i] = i;
  isomap_internal::SquaredGeodesics(graph, sources, threads, &buffers->paths, rows);
  const TopEigenpairs top =
      isomap_internal::CentredTopEigenpairs(rows, n, threads, options.seed, &buffers->mds);
  Embedding coordinates(n, 2);
  for (int c = 0; c < 2; ++c) {
    summary->eigenvalues[c] = top.values[c];
    coordinates.col(c) = top.vectors.col(c) * AxisScale(top.values[c]);
  }
  return coordinates;
}

// The landmarks' squared geodesics among themselves: landmarks × landmarks, row a from rows[a].
void LandmarkMatrix(const float* rows,
                    int n,
                    const std::vector<int32_t>& landmarks,
                    std::vector<float>* delta) {
  const size_t count = landmarks.size();
  delta->resize(count * count);
  for (size_t a = 0; a < count; ++a) {
    for (size_t b = 0; b < count; ++b) (*delta)[a * count + b] = rows[a * n + landmarks[b]];
  }
}

// Distance-based triangulation of every node from its squared geodesics to the landmarks
// (column v of rows, landmarks × n): y = −½ L♯ (δ_v − δ̄), L♯ rows v_c / √λ_c, δ̄ the mean
// of the landmark matrix's columns. An axis without a positive eigenvalue stays 0.
Embedding Triangulate(const float* rows,
                      int n,
                      const std::vector<float>& delta,
                      const TopEigenpairs& top,
                      int threads) {
  const int count = static_cast<int>(top.vectors.rows());
  // y = offset + Σ_a weights(a) δ_v(a), weights(a, c) = −½ v_c(a) / √λ_c and
  // offset(c) = −Σ_a weights(a, c) δ̄(a).
  Eigen::Matrix<double, Eigen::Dynamic, 2> weights(count, 2);
  for (int c = 0; c < 2; ++c) {
    const double scale = AxisScale(top.values[c]);
    weights.col(c) = scale > 0 ? Eigen::VectorXd(-0.5 * top.vectors.col(c) / scale)
                               : Eigen::VectorXd::Zero(count);
  }
  Eigen::RowVector2d offset = Eigen::RowVector2d::Zero();
  for (int a = 0; a < count; ++a) {
    double mean = 0;
    for (int b = 0; b < count; ++b) mean += delta[static_cast<size_t>(a) * count + b];
    offset -= weights.row(a) * (mean / count);
  }
  Embedding coordinates(n, 2);
  constexpr int kChunk = 2048;  // nodes per task: their sums stay in the first-level cache
  isomap_internal::ParallelFor(threads, (n + kChunk - 1) / kChunk, [&](int64_t task, int) {
    const int v0 = static_cast<int>(task) * kChunk;
    const int v1 = std::min(n, v0 + kChunk);
    std::vector<double> x(v1 - v0, offset(0));
    std::vector<double> y(v1 - v0, offset(1));
    for (int a = 0; a < count; ++a) {
      const float* row = rows + static_cast<size_t>(a) * n;
      const double wx = weights(a, 0);
      const double wy = weights(a, 1);
      for (int v = v0; v < v1; ++v) {
        x[v - v0] += wx * row[v];
        y[v - v0] += wy * row[v];
      }
    }
    for (int v = v0; v < v1; ++v) coordinates.row(v) << x[v - v0], y[v - v0];
  });
  return coordinates;
}

// Landmark Isomap (de Silva & Tenenbaum 2003) on the renumbered graph: max-min landmarks from
// `first`, their squared geodesics to every node, MDS of the landmarks' own, and every node
// triangulated from its distances to the landmarks.
Embedding LandmarkEmbedding(const CsrGraph& graph,
                            int32_t first,
                            const IsomapOptions& options,
                            int threads,
                            IsomapWorkspace::Buffers* buffers,
                            IsomapSummary* summary) {
  const int n = graph.nodes();
  const std::vector<int32_t> landmarks =
      isomap_internal::MaxMinLandmarks(graph, options.landmarks, first);
  const int count = static_cast<int>(landmarks.size());
  float* rows = buffers->distances.Reserve(static_cast<size_t>(count) * n);
  isomap_internal::SquaredGeodesics(graph, landmarks, threads, &buffers->paths, rows);
  LandmarkMatrix(rows, n, landmarks, &buffers->landmark_distances);
  const TopEigenpairs top = isomap_internal::CentredTopEigenpairs(
      buffers->landmark_distances.data(), count, threads, options.seed, &buffers->mds);
  summary->landmarks = count;
  summary->eigenvalues[0] = top.values[0];
  summary->eigenvalues[1] = top.values[1];
  return Triangulate(rows, n, buffers->landmark_distances, top, threads);
}

// Centres the columns and makes each column's coordinate of largest magnitude (the lowest index
// among equal ones) positive, so the embedding does not depend on the eigensolver's signs.
void Normalize(Embedding* coordinates) {
  if (coordinates->rows() == 0) return;
  const Eigen::RowVector2d mean = coordinates->colwise().mean();
  coordinates->rowwise() -= mean;
  for (int c = 0; c < 2; ++c) {
    Eigen::Index at = 0;
    coordinates->col(c).cwiseAbs().maxCoeff(&at);
    if ((*coordinates)(at, c) < 0) coordinates->col(c) *= -1;
  }
}

}  // namespace

namespace isomap_internal {

bool HasAvx2Fma() {
#if EFASE_ISOMAP_X86_DISPATCH
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
#else
  return false;
#endif
}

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

HugeFloatArray::~HugeFloatArray() { Release(); }

void HugeFloatArray::Release() {
  if (data_ == nullptr) return;
#if defined(__linux__)
  munmap(data_, bytes_);
#else
  std::free(data_);
#endif
  data_ = nullptr;
  bytes_ = 0;
}

float* HugeFloatArray::Reserve(size_t count) {
  constexpr size_t kHugePage = size_t{2} << 20;
  const size_t needed = std::max<size_t>(count, 1) * sizeof(float);
  if (needed <= bytes_) return static_cast<float*>(data_);
  Release();
  const size_t bytes = (needed + kHugePage - 1) / kHugePage * kHugePage;
#if defined(__linux__)
  // Huge pages need 2 MiB-aligned ranges: recent kernels align large anonymous mappings
  // themselves, older ones not, so the advice covers the aligned part of the mapping.
  void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) throw std::bad_alloc();
  const uintptr_t begin = reinterpret_cast<uintptr_t>(p);
  const uintptr_t aligned = (begin + kHugePage - 1) / kHugePage * kHugePage;
  if (aligned < begin + bytes)
    madvise(reinterpret_cast<void*>(aligned), begin + bytes - aligned, MADV_HUGEPAGE);
#else
  void* p = std::aligned_alloc(64, bytes);
  if (p == nullptr) throw std::bad_alloc();
#endif
  data_ = p;
  bytes_ = bytes;
  return static_cast<float*>(data_);
}

}  // namespace isomap_internal

Status IsomapOptions::Check() const {
  if (neighbours < 1) return OptionError("neighbours", neighbours, "must be at least 1");
  if (exact_limit < 16) return OptionError("exact_limit", exact_limit, "must be at least 16");
  if (landmarks < 16) return OptionError("landmarks", landmarks, "must be at least 16");
  if (landmarks >= exact_limit) {
    return OptionError(
        "landmarks", landmarks, "must be below exact_limit (" + std::to_string(exact_limit) + ")");
  }
  if (threads < 0) return OptionError("threads", threads, "must be at least 0 (0 = all cores)");
  return Status::Ok();
}

IsomapWorkspace::IsomapWorkspace() : buffers_(new Buffers) {}

IsomapWorkspace::~IsomapWorkspace() { delete buffers_; }

Result<IsomapResult> Isomap(const PointMatrix& points,
                            const IsomapOptions& options,
                            IsomapWorkspace* workspace) {
  const auto start = std::chrono::steady_clock::now();
  EFASE_RETURN_IF_ERROR(options.Check());
  const int n = static_cast<int>(points.rows());
  const int k = options.neighbours;
  if (n < k + 1) {
    return Status::Error("a cluster of " + std::to_string(n) +
                         " frames is too small for Isomap with k = " + std::to_string(k) +
                         ": it needs at least " + std::to_string(k + 1));
  }
  EFASE_RETURN_IF_ERROR(CheckFinite(points));
  std::unique_ptr<IsomapWorkspace> own;
  if (workspace == nullptr) {
    own = std::make_unique<IsomapWorkspace>();
    workspace = own.get();
  }
  IsomapWorkspace::Buffers& buffers = workspace->buffers();
  const int threads = ThreadCount(options.threads);

  IsomapResult result;
  IsomapSummary& summary = result.summary;
  summary.points = n;
  const std::vector<int32_t> order = NeighbourGraph(points, k, threads, &buffers, &summary);
  Embedding ordered;
  if (n <= options.exact_limit) {
    summary.method = IsomapMethod::kExact;
    ordered = ExactEmbedding(buffers.ordered_graph, options, threads, &buffers, &summary);
  } else {
    summary.method = IsomapMethod::kLandmark;
    // The first landmark: a seeded random point (mt19937_64 is the same on every platform;
    // the standard distributions are not).
    std::mt19937_64 rng(options.seed);
    const int32_t first_point = static_cast<int32_t>(rng() % static_cast<uint64_t>(n));
    const int32_t first =
        static_cast<int32_t>(std::find(order.begin(), order.end(), first_point) - order.begin());
    ordered = LandmarkEmbedding(buffers.ordered_graph, first, options, threads, &buffers, &summary);
  }
  result.coordinates.resize(n, 2);
  for (int i = 0; i < n; ++i) result.coordinates.row(order[i]) = ordered.row(i);
  Normalize(&result.coordinates);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace efase::database
