#include "tests/support/model_fixture.h"

#include <algorithm>
#include <map>
#include <mutex>

#include <unistd.h>

#include "database/isomap.h"
#include "database/pca.h"

#include "pipeline/importer.h"
#include "pipeline/motion_model.h"
#include "tests/support/sim_session.h"
#include "tests/support/test_support.h"

namespace efase::pipeline {
namespace {

// Six sentences in four emotions: 24 takes, every phone of the corpus sentences many times.
constexpr int kSentences = 6;
constexpr uint64_t kSeed = 17;

std::string Join(const std::vector<std::string>& ids) {
  std::string s;
  for (const auto& id : ids) s += id + ",";
  return s;
}

}  // namespace

std::filesystem::path ModelSession() { return testing::CachedSession(kSentences, kSeed); }

std::filesystem::path TestDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const auto dir =
      std::filesystem::temp_directory_path() / ("efase_model_" + std::to_string(::getpid()) + "_" +
                                                info->test_suite_name() + "_" + info->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  testing::RemoveWhenAllPassed(dir);
  return dir;
}

std::string IngestedCopy(const std::filesystem::path& dir,
                         const std::vector<std::string>& leave_out) {
  // The ingested bases, one per set of left-out takes, removed when the test program ends.
  struct Bases {
    std::map<std::string, std::filesystem::path> paths;
    ~Bases() {
      std::error_code ignored;
      for (const auto& [key, path] : paths) {
        for (const char* suffix : {"", "-wal", "-shm"}) {
          std::filesystem::remove(path.string() + suffix, ignored);
        }
      }
    }
  };
  static std::mutex mutex;
  static Bases bases;
  auto& made = bases.paths;
  std::lock_guard lock(mutex);
  const std::string key = Join(leave_out);
  auto it = made.find(key);
  if (it == made.end()) {
    const auto base =
        std::filesystem::temp_directory_path() / ("efase_model_base_" + std::to_string(::getpid()) +
                                                  "_" + std::to_string(made.size()) + ".sqlite");
    std::filesystem::remove(base);
    auto items = ItemsFromSession((ModelSession() / "session.json").string());
    EXPECT_TRUE(items.ok()) << items.message();
    std::vector<ImportItem> kept;
    for (const auto& item : *items) {
      if (std::find(leave_out.begin(), leave_out.end(), item.tags.id) == leave_out.end()) {
        kept.push_back(item);
      }
    }
    {
      auto store = store::OpenOrDie(base.string());
      auto report = ImportTakes(*store, kept, {});
      EXPECT_TRUE(report.ok()) << report.message();
      EXPECT_EQ(report->failed, 0);
    }
    it = made.emplace(key, base).first;
  }
  const auto copy = dir / "model.sqlite";
  std::filesystem::copy_file(it->second, copy, std::filesystem::copy_options::overwrite_existing);
  return copy.string();
}

void IngestOne(store::Store& store, const std::string& id) {
  auto items = ItemsFromSession((ModelSession() / "session.json").string()).value();
  items.erase(std::remove_if(
                  items.begin(), items.end(), [&](const ImportItem& i) { return i.tags.id != id; }),
              items.end());
  ASSERT_EQ(items.size(), 1u) << id;
  auto report = ImportTakes(store, items, {});
  ASSERT_TRUE(report.ok()) << report.message();
  EXPECT_EQ(report->ingested, 1);
}

void ExpectSameModel(store::Store& a, store::Store& b, double map_tolerance) {
  const auto na = a.ListNodes("").value();
  const auto nb = b.ListNodes("").value();
  ASSERT_EQ(na.size(), nb.size());
  for (size_t i = 0; i < na.size(); ++i) {
    EXPECT_EQ(na[i].id, nb[i].id);
    EXPECT_EQ(na[i].take, nb[i].take);
    EXPECT_EQ(na[i].phone, nb[i].phone);
    EXPECT_EQ(na[i].first_frame, nb[i].first_frame);
    EXPECT_EQ(na[i].frames, nb[i].frames);
    EXPECT_EQ(na[i].pred, nb[i].pred);
    EXPECT_EQ(na[i].succ, nb[i].succ);
    EXPECT_EQ(na[i].deleted, nb[i].deleted);
  }
  const auto sa = a.LoadModel().value();
  const auto sb = b.LoadModel().value();
  ASSERT_TRUE(sa.pca && sb.pca);
  EXPECT_EQ(sa.pca->sums.count, sb.pca->sums.count);
  const double scale = sb.pca->sums.scatter.cwiseAbs().maxCoeff();
  // Sums around different reference frames differ; compare the covariance they give.
  auto covariance = [](const database::PcaSums& s) {
    const Eigen::VectorXd c = s.sum / static_cast<double>(s.count);
    return Eigen::MatrixXd(s.scatter / static_cast<double>(s.count) - c * c.transpose());
  };
  EXPECT_LT((covariance(sa.pca->sums) - covariance(sb.pca->sums)).cwiseAbs().maxCoeff(),
            1e-9 * scale / static_cast<double>(sb.pca->sums.count) + 1e-9);
  EXPECT_EQ(sa.pca->basis->dims(), sb.pca->basis->dims());
  EXPECT_LE(database::ReconstructionChangeMm(*sa.pca->basis, *sb.pca->basis, sb.pca->sums),
            0.0100001);
  const auto ma = a.ListMaps().value();
  const auto mb = b.ListMaps().value();
  ASSERT_EQ(ma.size(), mb.size());
  for (size_t i = 0; i < ma.size(); ++i) {
    const auto pa = a.LoadMap(ma[i].phone, false).value();
    const auto pb = b.LoadMap(mb[i].phone, false).value();
    ASSERT_TRUE(pa && pb);
    ASSERT_EQ(pa->nodes, pb->nodes) << ma[i].phone;
    ASSERT_EQ(pa->frames, pb->frames) << ma[i].phone;
    const double residual =
        database::ProcrustesAlign(pa->coordinates, pb->coordinates, true).relative_residual;
    EXPECT_LT(residual, map_tolerance) << ma[i].phone;
  }
}

RebuildReport RebuildOrDie(store::Store& store, const RebuildOptions& options) {
  auto report = Rebuild(store, options);
  EXPECT_TRUE(report.ok()) << report.message();
  return report.ok() ? *report : RebuildReport{};
}

}  // namespace efase::pipeline
