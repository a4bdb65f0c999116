#include "database/isomap.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "tests/support/face_like_cluster.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::database {
namespace {

using testing::FaceLikeCluster;

// Three such sheets, shrunk to a third and set far apart (a scalene triangle of 400, 250, 470).
PointMatrix ThreeClusters(int n_each, uint64_t seed) {
  PointMatrix points(3 * n_each, 25);
  const double offsets[3][2] = {{0, 0}, {400, 0}, {0, 250}};
  for (int b = 0; b < 3; ++b) {
    PointMatrix blob = FaceLikeCluster(n_each, seed + b, 0.1) / 3;
    blob.col(0).array() += static_cast<float>(offsets[b][0]);
    blob.col(1).array() += static_cast<float>(offsets[b][1]);
    points.middleRows(b * n_each, n_each) = blob;
  }
  return points;
}

// A float32 .npy file (version 1.0) of `points`.
void WriteNpy(const std::filesystem::path& path, const PointMatrix& points) {
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" +
                       std::to_string(points.rows()) + ", " + std::to_string(points.cols()) +
                       "), }";
  header.append(64 - (10 + header.size() + 1) % 64, ' ');
  header += '\n';
  std::ofstream out(path, std::ios::binary);
  out.write("\x93NUMPY\x01\x00", 8);
  const uint16_t length = static_cast<uint16_t>(header.size());
  out.put(static_cast<char>(length & 0xff));
  out.put(static_cast<char>(length >> 8));
  out << header;
  out.write(reinterpret_cast<const char*>(points.data()),
            static_cast<std::streamsize>(points.size() * sizeof(float)));
  ASSERT_TRUE(out.good()) << "cannot write " << path;
}

Embedding ReadCsv(const std::filesystem::path& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << "cannot open " << path;
  std::vector<double> values;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream row(line);
    row.imbue(std::locale::classic());
    double x = 0;
    double y = 0;
    char comma = 0;
    row >> x >> comma >> y;
    EXPECT_TRUE(row && comma == ',') << path << ": bad row '" << line << "'";
    values.push_back(x);
    values.push_back(y);
  }
  Embedding e(values.size() / 2, 2);
  for (size_t i = 0; i < values.size() / 2; ++i) e.row(i) << values[2 * i], values[2 * i + 1];
  return e;
}

// scikit-learn's Isomap(n_neighbors=12, n_components=2) of each of `clouds`, through
// sklearn_isomap.py beside this file (the system Python has scikit-learn; one run for all).
std::vector<Embedding> SklearnIsomap(const std::vector<PointMatrix>& clouds) {
  const std::filesystem::path dir = testing::CreateTestDir();
  const std::filesystem::path script =
      std::filesystem::path(EFASE_TEST_SOURCE_DIR) / "sklearn_isomap.py";
  std::string command = "/usr/bin/python3 '" + script.string() + "'";
  for (size_t c = 0; c < clouds.size(); ++c) {
    const std::filesystem::path in = dir / ("points" + std::to_string(c) + ".npy");
    WriteNpy(in, clouds[c]);
    command += " '" + in.string() + "' '" +
               (dir / ("sklearn" + std::to_string(c) + ".csv")).string() + "'";
  }
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  std::vector<Embedding> embeddings;
  for (size_t c = 0; c < clouds.size(); ++c) {
    embeddings.push_back(ReadCsv(dir / ("sklearn" + std::to_string(c) + ".csv")));
  }
  return embeddings;
}

bool AllFinite(const Embedding& e) { return e.allFinite(); }

// 2,000 points (the iterative eigensolver) and 150 (the dense one).
TEST(Isomap, MatchesScikitLearn) {
  const PointMatrix points = FaceLikeCluster(2000, 11);
  const PointMatrix small = FaceLikeCluster(150, 44);
  const Result<IsomapResult> ours = Isomap(points, IsomapOptions{});
  const Result<IsomapResult> ours_small = Isomap(small, IsomapOptions{});
  ASSERT_TRUE(ours.ok()) << ours.message();
  ASSERT_TRUE(ours_small.ok()) << ours_small.message();
  EXPECT_EQ(ours->summary.method, IsomapMethod::kExact);
  EXPECT_EQ(ours->summary.points, 2000);
  EXPECT_EQ(ours->summary.components, 1);
  EXPECT_EQ(ours->summary.joined_edges, 0);
  EXPECT_GT(ours->summary.eigenvalues[0], ours->summary.eigenvalues[1]);
  EXPECT_GT(ours->summary.eigenvalues[1], 0);
  ASSERT_TRUE(AllFinite(ours->coordinates));
  ASSERT_TRUE(AllFinite(ours_small->coordinates));
  EXPECT_NEAR(ours->coordinates.col(0).mean(), 0, 1e-9 * ours->coordinates.norm());
  EXPECT_NEAR(ours->coordinates.col(1).mean(), 0, 1e-9 * ours->coordinates.norm());
  // Column 0 is the larger MDS axis.
  EXPECT_GT(ours->coordinates.col(0).squaredNorm(), ours->coordinates.col(1).squaredNorm());
  const std::vector<Embedding> sklearn = SklearnIsomap({points, small});
  ASSERT_EQ(sklearn.size(), 2u);
  ASSERT_EQ(sklearn[0].rows(), 2000);
  ASSERT_EQ(sklearn[1].rows(), 150);
  const ProcrustesResult fit = ProcrustesAlign(ours->coordinates, sklearn[0], /*with_scale=*/true);
  const ProcrustesResult fit_small =
      ProcrustesAlign(ours_small->coordinates, sklearn[1], /*with_scale=*/true);
  RecordProperty("relative_residual", std::to_string(fit.relative_residual));
  RecordProperty("relative_residual_150", std::to_string(fit_small.relative_residual));
  std::printf("vs scikit-learn: relative residual %.2e (2000 points, %.3f s), %.2e (150)\n",
              fit.relative_residual,
              ours->summary.seconds,
              fit_small.relative_residual);
  EXPECT_LT(fit.relative_residual, 0.01);
  EXPECT_LT(fit_small.relative_residual, 0.01);
  EXPECT_NEAR(fit.transform.scale, 1, 0.01);  // the same units, not just the same shape
  EXPECT_NEAR(fit_small.transform.scale, 1, 0.01);
}

TEST(Isomap, JoinsComponentsLikeScikitLearn) {
  const PointMatrix points = ThreeClusters(500, 21);
  const Result<IsomapResult> ours = Isomap(points, IsomapOptions{});
  ASSERT_TRUE(ours.ok()) << ours.message();
  EXPECT_EQ(ours->summary.components, 3);
  EXPECT_EQ(ours->summary.joined_edges, 3);
  ASSERT_TRUE(AllFinite(ours->coordinates));
  const Embedding sklearn = SklearnIsomap({points}).at(0);
  ASSERT_EQ(sklearn.rows(), points.rows());
  const ProcrustesResult fit = ProcrustesAlign(ours->coordinates, sklearn, /*with_scale=*/true);
  RecordProperty("relative_residual", std::to_string(fit.relative_residual));
  std::printf("three clusters vs scikit-learn: relative residual %.2e\n", fit.relative_residual);
  EXPECT_LT(fit.relative_residual, 0.01);
  // Within each cluster too, not only the clusters' places.
  for (int b = 0; b < 3; ++b) {
    const ProcrustesResult part =
        ProcrustesAlign(fit.transform.Apply(ours->coordinates).middleRows(b * 500, 500),
                        sklearn.middleRows(b * 500, 500),
                        /*with_scale=*/false);
    EXPECT_LT(part.relative_residual, 0.05) << "cluster " << b;
  }
}

TEST(Isomap, LandmarksApproximateExact) {
  const PointMatrix points = FaceLikeCluster(5000, 31);
  const Result<IsomapResult> exact = Isomap(points, IsomapOptions{});
  ASSERT_TRUE(exact.ok()) << exact.message();
  IsomapOptions options;
  options.exact_limit = 2000;
  options.landmarks = 400;
  const Result<IsomapResult> landmark = Isomap(points, options);
  ASSERT_TRUE(landmark.ok()) << landmark.message();
  EXPECT_EQ(landmark->summary.method, IsomapMethod::kLandmark);
  EXPECT_EQ(landmark->summary.landmarks, 400);
  ASSERT_TRUE(AllFinite(landmark->coordinates));
  const ProcrustesResult fit =
      ProcrustesAlign(landmark->coordinates, exact->coordinates, /*with_scale=*/true);
  RecordProperty("relative_residual", std::to_string(fit.relative_residual));
  std::printf("landmark (400 of 5000) vs exact: relative residual %.4f\n", fit.relative_residual);
  EXPECT_LT(fit.relative_residual, 0.02);
  // The same seed, the same landmarks.
  const Result<IsomapResult> again = Isomap(points, options);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->coordinates, landmark->coordinates);
}

TEST(Isomap, LandmarksOnJoinedComponents) {
  const PointMatrix points = ThreeClusters(600, 51);
  const Result<IsomapResult> exact = Isomap(points, IsomapOptions{});
  IsomapOptions options;
  options.exact_limit = 1000;
  options.landmarks = 300;
  const Result<IsomapResult> landmark = Isomap(points, options);
  ASSERT_TRUE(exact.ok() && landmark.ok());
  EXPECT_EQ(landmark->summary.components, 3);
  EXPECT_EQ(landmark->summary.joined_edges, 3);
  ASSERT_TRUE(AllFinite(landmark->coordinates));
  EXPECT_LT(ProcrustesAlign(landmark->coordinates, exact->coordinates, true).relative_residual,
            0.02);
}

TEST(Isomap, ReusesWorkspace) {
  IsomapWorkspace workspace;
  const PointMatrix big = FaceLikeCluster(1200, 41);
  const PointMatrix small = FaceLikeCluster(400, 42);
  const Result<IsomapResult> fresh = Isomap(small, IsomapOptions{});
  ASSERT_TRUE(Isomap(big, IsomapOptions{}, &workspace).ok());
  const Result<IsomapResult> reused = Isomap(small, IsomapOptions{}, &workspace);
  ASSERT_TRUE(fresh.ok() && reused.ok());
  EXPECT_EQ(fresh->coordinates, reused->coordinates);
}

TEST(Isomap, DeterministicAcrossThreads) {
  const PointMatrix points = FaceLikeCluster(900, 43);
  IsomapOptions one;
  one.threads = 1;
  IsomapOptions three;
  three.threads = 3;
  const Result<IsomapResult> a = Isomap(points, one);
  const Result<IsomapResult> b = Isomap(points, three);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->coordinates, b->coordinates);
}

TEST(Isomap, NeverReturnsNaN) {
  // All points equal: every distance 0, B = 0.
  const PointMatrix same = PointMatrix::Constant(400, 25, 3.5f);
  const Result<IsomapResult> flat = Isomap(same, IsomapOptions{});
  ASSERT_TRUE(flat.ok()) << flat.message();
  EXPECT_TRUE(AllFinite(flat->coordinates));
  EXPECT_EQ(flat->coordinates.cwiseAbs().maxCoeff(), 0);
  // Points on a line: one positive eigenvalue, the second axis has none.
  PointMatrix line = PointMatrix::Zero(500, 25);
  for (int i = 0; i < 500; ++i) line(i, 3) = static_cast<float>(i);
  const Result<IsomapResult> straight = Isomap(line, IsomapOptions{});
  ASSERT_TRUE(straight.ok()) << straight.message();
  EXPECT_TRUE(AllFinite(straight->coordinates));
  EXPECT_NEAR(std::abs(straight->coordinates(499, 0) - straight->coordinates(0, 0)), 499, 1e-2);
  EXPECT_LT(straight->coordinates.col(1).cwiseAbs().maxCoeff(), 1e-3 * 499);  // float rounding
  // The smallest cluster allowed, and duplicates among points.
  PointMatrix tiny = FaceLikeCluster(13, 45);
  tiny.row(5) = tiny.row(2);
  const Result<IsomapResult> smallest = Isomap(tiny, IsomapOptions{});
  ASSERT_TRUE(smallest.ok()) << smallest.message();
  EXPECT_TRUE(AllFinite(smallest->coordinates));
  // Landmarks on duplicates.
  IsomapOptions options;
  options.exact_limit = 100;
  options.landmarks = 50;
  const Result<IsomapResult> landmark = Isomap(same.topRows(300), options);
  ASSERT_TRUE(landmark.ok()) << landmark.message();
  EXPECT_TRUE(AllFinite(landmark->coordinates));
}

TEST(Isomap, RejectsTooFewPoints) {
  const Result<IsomapResult> r = Isomap(FaceLikeCluster(9, 1), IsomapOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.message(),
            "a cluster of 9 frames is too small for Isomap with k = 12: it needs at least 13");
}

TEST(Isomap, RejectsNonFinitePoint) {
  PointMatrix points = FaceLikeCluster(100, 2);
  points(17, 3) = std::numeric_limits<float>::quiet_NaN();
  const Result<IsomapResult> r = Isomap(points, IsomapOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), HasSubstr("point 17, coordinate 3 is nan")) << r.message();
  points(17, 3) = 0;
  points(40, 0) = std::numeric_limits<float>::infinity();
  EXPECT_THAT(Isomap(points, IsomapOptions{}).message(),
              HasSubstr("point 40, coordinate 0 is inf"));
}

TEST(Isomap, RejectsBadOptions) {
  const PointMatrix points = FaceLikeCluster(100, 3);
  const auto message = [&](auto change) {
    IsomapOptions options;
    change(options);
    EXPECT_EQ(options.Check().message(), Isomap(points, options).message());
    return options.Check().message();
  };
  EXPECT_EQ(message([](IsomapOptions& o) { o.neighbours = 0; }),
            "IsomapOptions.neighbours = 0: must be at least 1");
  EXPECT_EQ(message([](IsomapOptions& o) { o.exact_limit = 15; }),
            "IsomapOptions.exact_limit = 15: must be at least 16");
  EXPECT_EQ(message([](IsomapOptions& o) { o.landmarks = 8; }),
            "IsomapOptions.landmarks = 8: must be at least 16");
  EXPECT_EQ(message([](IsomapOptions& o) { o.landmarks = 10000; }),
            "IsomapOptions.landmarks = 10000: must be below exact_limit (10000)");
  EXPECT_EQ(message([](IsomapOptions& o) { o.threads = -1; }),
            "IsomapOptions.threads = -1: must be at least 0 (0 = all cores)");
  EXPECT_TRUE(IsomapOptions{}.Check().ok());
}

// A known similarity with a reflection: y = s · x R + t.
TEST(Procrustes, RecoversSimilarityWithReflection) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal(0, 1);
  const Embedding x = Embedding::NullaryExpr(50, 2, [&] { return normal(rng); });
  const double angle = 0.7;
  Eigen::Matrix2d rotation;
  rotation << std::cos(angle), std::sin(angle), std::sin(angle), -std::cos(angle);  // det −1
  Transform2 truth;
  truth.rotation = rotation;
  truth.scale = 2.5;
  truth.translation << 3, -4;
  const Embedding y = truth.Apply(x);
  const ProcrustesResult fit = ProcrustesAlign(x, y, /*with_scale=*/true);
  EXPECT_LT((fit.transform.rotation - rotation).norm(), 1e-12);
  EXPECT_NEAR(fit.transform.scale, 2.5, 1e-12);
  EXPECT_LT((fit.transform.translation - truth.translation).norm(), 1e-12);
  EXPECT_LT(fit.relative_residual, 1e-12);
}

TEST(Procrustes, RigidKeepsScale) {
  std::mt19937_64 rng(6);
  std::normal_distribution<double> normal(0, 1);
  const Embedding x = Embedding::NullaryExpr(40, 2, [&] { return normal(rng); });
  Transform2 truth;
  truth.rotation << 0, 1, -1, 0;
  truth.scale = 3;
  truth.translation << 1, 2;
  const ProcrustesResult fit = ProcrustesAlign(x, truth.Apply(x), /*with_scale=*/false);
  EXPECT_EQ(fit.transform.scale, 1);
  EXPECT_LT((fit.transform.rotation - truth.rotation).norm(), 1e-12);
  // The rigid fit cannot explain the scale: its residual is the scale's part of the target.
  EXPECT_NEAR(fit.relative_residual, 2.0 / 3.0, 1e-12);
  // Unrelated points: nothing explained, the similarity's residual is close to 1.
  const Embedding noise = Embedding::NullaryExpr(40, 2, [&] { return normal(rng); });
  EXPECT_GT(ProcrustesAlign(x, noise, true).relative_residual, 0.8);
}

// Points of a plane in 25-D (a linear image of 2-D parameters) with known coordinates that are
// another linear image of the same parameters: new points placed from their neighbours get the
// linear map's coordinates.
TEST(PlaceByNeighbours, FollowsLinearMap) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> uniform(0, 10);
  std::normal_distribution<double> normal(0, 1);
  const Eigen::MatrixXd into = Eigen::MatrixXd::NullaryExpr(2, 25, [&] { return normal(rng); });
  Eigen::Matrix2d map;
  map << 1.5, 0.3, -0.4, 0.8;
  const auto sample = [&](int n, Eigen::MatrixXd* parameters) {
    *parameters = Eigen::MatrixXd::NullaryExpr(n, 2, [&] { return uniform(rng); });
    return PointMatrix((*parameters * into).cast<float>());
  };
  Eigen::MatrixXd known_parameters;
  const PointMatrix known = sample(2000, &known_parameters);
  const Embedding known_coordinates = known_parameters * map;
  // New points well inside the known ones.
  const Eigen::MatrixXd fresh_parameters =
      Eigen::MatrixXd::NullaryExpr(200, 2, [&] { return 1 + 0.8 * uniform(rng); });
  const PointMatrix fresh = (fresh_parameters * into).cast<float>();
  const Embedding placed = PlaceByNeighbours(known, known_coordinates, fresh);
  ASSERT_EQ(placed.rows(), 200);
  const Embedding expected = fresh_parameters * map;
  // Neighbours are ~0.2 apart; the regularization costs a small part of that.
  EXPECT_LT((placed - expected).rowwise().norm().maxCoeff(), 0.01);
  // Fewer known points than neighbours: all five of them, still (nearly) the linear map.
  const Embedding few =
      PlaceByNeighbours(known.topRows(5), known_coordinates.topRows(5), fresh.topRows(20), 12);
  EXPECT_LT((few - expected.topRows(20)).rowwise().norm().maxCoeff(), 0.1);
}

TEST(PlaceByNeighbours, CopyOfKnownPointGetsItsCoordinates) {
  PointMatrix known = FaceLikeCluster(300, 8);
  Embedding coordinates(300, 2);
  for (int i = 0; i < 300; ++i) coordinates.row(i) << 0.37 * i, -0.11 * i * i;
  PointMatrix fresh(3, 25);
  fresh.row(0) = known.row(17);
  fresh.row(1) = known.row(230);
  fresh.row(2).setConstant(std::numeric_limits<float>::quiet_NaN());
  const Embedding placed = PlaceByNeighbours(known, coordinates, fresh, 12);
  EXPECT_EQ(placed.row(0), coordinates.row(17));
  EXPECT_EQ(placed.row(1), coordinates.row(230));
  EXPECT_TRUE(std::isnan(placed(2, 0)) && std::isnan(placed(2, 1)));  // missing stays missing
}

TEST(NeighbourAccuracy, SeparableLabelsScoreOne) {
  // Two labels in two far-apart squares; every point its own group.
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> uniform(0, 1);
  Embedding e(200, 2);
  std::vector<int> labels(200);
  std::vector<int> groups(200);
  for (int i = 0; i < 200; ++i) {
    labels[i] = i % 2;
    groups[i] = i;
    e.row(i) << uniform(rng) + 10 * labels[i], uniform(rng);
  }
  EXPECT_EQ(NeighbourAccuracy(e, labels, groups, 5), 1.0);
  // Shuffled labels vote by chance.
  std::vector<int> shuffled = labels;
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  EXPECT_LT(NeighbourAccuracy(e, shuffled, groups, 5), 0.75);
}

TEST(NeighbourAccuracy, AFewVotersEstimateTheWholeAccuracy) {
  // Two overlapping clouds of 20,000 points in takes of 50: the accuracy of every point against
  // that of every 8th (max_voters 2,500), which must be within a few standard errors of it.
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0, 1);
  const int n = 20000;
  Embedding e(n, 2);
  std::vector<int> labels(n), groups(n);
  for (int i = 0; i < n; ++i) {
    groups[i] = i / 50;
    labels[i] = groups[i] % 2;
    e.row(i) << normal(rng) + 1.2 * labels[i], normal(rng);
  }
  const double all = NeighbourAccuracy(e, labels, groups, 5);
  EXPECT_GT(all, 0.6);
  EXPECT_LT(all, 0.9);
  const double some = NeighbourAccuracy(e, labels, groups, 5, 2500);
  EXPECT_NE(some, all);                                 // another set of voters ...
  EXPECT_NEAR(some, all, 4 * 0.5 / std::sqrt(2500.0));  // ... with about the same share
  // As many voters allowed as there are points: every point votes.
  EXPECT_EQ(NeighbourAccuracy(e, labels, groups, 5, n), all);
}

TEST(NeighbourAccuracy, ExcludesOwnGroup) {
  // Four takes of two nearly equal frames each, at the corners of a unit square, labels
  // alternating around it: a frame's nearest frame of another take has the other label.
  Embedding e(8, 2);
  e << 0, 0, 0, 0.01,  // take 0, label 0
      1, 0, 1, 0.01,   // take 1, label 1
      0, 1, 0, 1.01,   // take 2, label 1
      1, 1, 1, 1.01;   // take 3, label 0
  const std::vector<int> labels = {0, 0, 1, 1, 1, 1, 0, 0};
  const std::vector<int> groups = {0, 0, 1, 1, 2, 2, 3, 3};
  // k = 1: each frame's nearest eligible frame is of another take and the other label.
  EXPECT_EQ(NeighbourAccuracy(e, labels, groups, 1), 0.0);
  // Without groups (every frame its own) the twin in the same take votes: all right.
  const std::vector<int> own = {0, 1, 2, 3, 4, 5, 6, 7};
  EXPECT_EQ(NeighbourAccuracy(e, labels, own, 1), 1.0);
}

TEST(NeighbourAccuracy, TiesGoToTheNearest) {
  Embedding e(3, 2);
  e << 0, 0, 1, 0, 3, 0;
  // Point 0 is voted by 1 (label 7, nearer) and 2 (label 8): a tie, the nearer wins.
  const std::vector<int> labels = {7, 7, 8};
  const std::vector<int> groups = {0, 1, 2};
  // Point 0: right (7); point 1: neighbours 0 (7) and 2 (8), nearer is 0 → right; point 2:
  // neighbours 1 (7) and 0 (7) → wrong.
  EXPECT_DOUBLE_EQ(NeighbourAccuracy(e, labels, groups, 2), 2.0 / 3.0);
}

TEST(NeighbourAccuracy, NaNWhenNothingCanVote) {
  Embedding e(4, 2);
  e << 0, 0, 1, 0, 2, 0, 3, 0;
  EXPECT_TRUE(std::isnan(NeighbourAccuracy(e, {0, 1, 0, 1}, {5, 5, 5, 5}, 3)));
  EXPECT_TRUE(std::isnan(NeighbourAccuracy(Embedding(0, 2), {}, {}, 3)));
}

}  // namespace
}  // namespace efase::database

namespace efase::database {
namespace {

// The k-NN vote by a plain scan over all points, the definition the fast search must match.
double ScanAccuracy(const Embedding& xy,
                    const std::vector<int>& labels,
                    const std::vector<int>& groups,
                    int k) {
  int voters = 0, right = 0;
  for (Eigen::Index i = 0; i < xy.rows(); ++i) {
    std::vector<std::pair<double, int>> near;
    for (Eigen::Index j = 0; j < xy.rows(); ++j) {
      if (groups[j] != groups[i])
        near.emplace_back((xy.row(j) - xy.row(i)).squaredNorm(), static_cast<int>(j));
    }
    if (near.empty()) continue;
    std::sort(near.begin(), near.end());
    near.resize(std::min<size_t>(near.size(), k));
    std::vector<std::pair<int, int>> tally;
    for (const auto& [d, j] : near) {
      auto it = std::find_if(
          tally.begin(), tally.end(), [&](const auto& t) { return t.first == labels[j]; });
      if (it == tally.end())
        tally.emplace_back(labels[j], 1);
      else
        ++it->second;
    }
    auto winner = tally.begin();
    for (auto it = tally.begin(); it != tally.end(); ++it)
      if (it->second > winner->second) winner = it;
    ++voters;
    right += winner->first == labels[i];
  }
  return static_cast<double>(right) / voters;
}

TEST(NeighbourAccuracy, MatchesAPlainScan) {
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  for (int n : {50, 700, 3000}) {
    Embedding xy(n, 2);
    std::vector<int> labels(n), groups(n);
    for (int i = 0; i < n; ++i) {
      labels[i] = i % 4;
      groups[i] = i / 17;
      // Clumps of every label, overlapping, on a grid of exact coordinates (many ties).
      xy(i, 0) = std::round(4 * (labels[i] + 1.5 * normal(rng))) / 4;
      xy(i, 1) = std::round(4 * (0.5 * labels[i] + normal(rng))) / 4;
    }
    EXPECT_DOUBLE_EQ(NeighbourAccuracy(xy, labels, groups, 5), ScanAccuracy(xy, labels, groups, 5))
        << n;
  }
}

}  // namespace
}  // namespace efase::database
