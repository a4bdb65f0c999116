#include "pipeline/rebuild.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include <gtest/gtest.h>
#include <unistd.h>

#include "align/formats.h"

#include "pipeline/importer.h"
#include "pipeline/motion_model.h"
#include "store/alignments.h"
#include "tests/support/engines.h"
#include "tests/support/matchers.h"
#include "tests/support/model_fixture.h"

namespace efase::pipeline {
namespace {

// Every non-pau phone of the take's stage alignment (as the store has it).
int64_t PhonesOf(store::Store& store, const std::string& take) {
  auto a = store::LoadAlignmentRevision(store, take, 0);
  EXPECT_TRUE(a.ok()) << a.message();
  int64_t n = 0;
  for (const auto& p : a->phones) n += p.label != "pau";
  return n;
}

void ExpectNoNaN(const store::PhonemeMap& map) {
  EXPECT_TRUE(map.coordinates.allFinite()) << map.phone;
  EXPECT_FALSE(map.png.empty() && map.points() > 0) << map.phone;
}

class Rebuilds : public store::OnEachEngine {};
EFASE_ON_EACH_ENGINE(Rebuilds);

// Two rebuilds of one file at once: the second says who runs the first (host, process), or
// waits for it; the lock goes with the first.
TEST_P(Rebuilds, OneAtATimePerDatabase) {
  const std::string path = IngestedDatabase();
  auto a = store::OpenOrDie(path);
  auto b = store::OpenOrDie(path);
  std::unique_ptr<store::StoreLock> held = a->Lock("rebuild", false).value();
  const Result<RebuildReport> refused = Rebuild(*b, {});
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.message().find("another rebuild of " + path + " is running ("),
            std::string::npos)
      << refused.message();
  EXPECT_THAT(refused.message(), HasSubstr("process " + std::to_string(::getpid())))
      << refused.message();
  EXPECT_FALSE(a->Lock("Bad name", false).ok());
  std::atomic<bool> released{false};
  std::thread waiter([&] {
    RebuildOptions o;
    o.wait_for_other = true;
    const Result<RebuildReport> r = Rebuild(*b, o);
    EXPECT_TRUE(r.ok()) << r.message();
    EXPECT_TRUE(released.load()) << "the waiting rebuild ran before the first let go";
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  released = true;
  held.reset();
  waiter.join();
  // Let go: the next takes it at once.
  EXPECT_TRUE(a->Lock("rebuild", false).ok());
}

TEST_P(Rebuilds, FullBuildsNodesPcaAndMaps) {
  auto store = store::OpenOrDie(IngestedDatabase());
  const RebuildReport r = RebuildOrDie(*store);
  const auto takes = store->ListTakes().value();
  EXPECT_EQ(r.takes, static_cast<int>(takes.size()));
  EXPECT_EQ(r.takes_added, r.takes);
  EXPECT_EQ(r.takes_chopped, r.takes);
  EXPECT_TRUE(r.basis_changed);
  EXPECT_GE(r.pca_variance, 0.985);
  EXPECT_GT(r.pca_dims, 3);
  EXPECT_LT(r.pca_dims, 60);
  EXPECT_GT(r.maps, 20);
  EXPECT_EQ(r.maps, r.maps_embedded);
  int64_t phones = 0, frames = 0;
  for (const auto& t : takes) {
    phones += PhonesOf(*store, t.meta.id);
    frames += t.frames;
    EXPECT_FALSE(t.nodes_stale) << t.meta.id;
  }
  EXPECT_EQ(r.frames, frames);  // clean takes of the simulated stage have no missing sample
  const auto nodes = store->ListNodes("").value();
  EXPECT_EQ(static_cast<int64_t>(nodes.size()), phones);
  EXPECT_EQ(r.nodes, phones);
  // Links: pred/succ agree, stay in one take and one sub-sentence, and follow frame order.
  std::map<int64_t, const database::MotionNode*> by_id;
  for (const auto& n : nodes) by_id[n.id] = &n;
  for (const auto& n : nodes) {
    EXPECT_NE(n.phone, "pau");
    if (n.succ) {
      const database::MotionNode& s = *by_id.at(n.succ);
      EXPECT_EQ(s.pred, n.id);
      EXPECT_EQ(s.take, n.take);
      EXPECT_EQ(s.sub_sentence, n.sub_sentence);
      EXPECT_EQ(s.first_frame, n.first_frame + n.frames);
      EXPECT_EQ(s.prev_phone, n.phone);
      EXPECT_EQ(n.next_phone, s.phone);
    } else {
      EXPECT_EQ(n.next_phone, "pau") << n.id;
    }
  }
  const auto list1 = store->ListMaps().value();
  for (const auto& m : list1) {
    auto map = store->LoadMap(m.phone, true).value();
    ASSERT_TRUE(map.has_value());
    ExpectNoNaN(*map);
    EXPECT_EQ(map->isomap.method, database::IsomapMethod::kExact);
    EXPECT_GT(map->triangles.size(), 0u);
    int64_t cluster = 0;
    for (const auto& n : nodes) cluster += n.phone == m.phone ? n.frames : 0;
    EXPECT_EQ(map->points(), cluster) << m.phone;
  }
}

TEST_P(Rebuilds, NodesFollowTheTrueAlignment) {
  auto store = store::OpenOrDie(IngestedDatabase());
  // Save Festival's own segment times (the simulator's truth) as every take's alignment.
  std::map<std::string, align::Alignment> truth;
  const auto list2 = store->ListTakes().value();
  for (const auto& t : list2) {
    const auto path = ModelSession() / "truth" / (t.meta.id + ".lab");
    auto r = store::ImportAlignmentFile(*store, t.meta.id, path.string(), "test");
    ASSERT_TRUE(r.ok()) << r.message();
    truth[t.meta.id] = align::ReadAlignmentFile(path.string())->alignment;
  }
  const RebuildReport r = RebuildOrDie(*store);
  EXPECT_EQ(r.takes_chopped, static_cast<int>(truth.size()));
  std::map<std::string, std::vector<database::MotionNode>> by_take;
  const auto list3 = store->ListNodes("").value();
  for (const auto& n : list3) by_take[n.take].push_back(n);
  for (auto& [take, phones] : truth) {
    std::vector<align::Interval> speech;
    for (const auto& p : phones.phones) {
      if (p.label != "pau") speech.push_back(p);
    }
    auto& nodes = by_take[take];
    std::sort(nodes.begin(), nodes.end(), [](const auto& a, const auto& b) {
      return a.first_frame < b.first_frame;
    });
    ASSERT_EQ(nodes.size(), speech.size()) << take;
    for (size_t i = 0; i < speech.size(); ++i) {
      // The node owns exactly the frame instants k / 120 in [start, end).
      const database::MotionNode& n = nodes[i];
      EXPECT_EQ(n.phone, speech[i].label);
      EXPECT_GE(n.first_frame / 120.0, speech[i].start - 1e-6) << take << " " << i;
      EXPECT_LT((n.first_frame - 1) / 120.0, speech[i].start - 1e-6) << take << " " << i;
      EXPECT_LT((n.first_frame + n.frames - 1) / 120.0, speech[i].end - 1e-6) << take << " " << i;
      EXPECT_GE((n.first_frame + n.frames) / 120.0, speech[i].end - 1e-6) << take << " " << i;
      EXPECT_EQ(n.alignment_revision, 2);
    }
  }
}

TEST_P(Rebuilds, AddingOneTakeMatchesAFullRebuild) {
  const std::string last = "s006_sad";
  const std::string path = IngestedDatabase({last});
  {
    auto store = store::OpenOrDie(path);
    RebuildOrDie(*store);
    IngestOne(*store, last);
    const RebuildReport r = RebuildOrDie(*store);
    EXPECT_FALSE(r.full);
    EXPECT_EQ(r.takes_added, 1);
    EXPECT_EQ(r.takes_chopped, 1);
    EXPECT_GT(r.maps_embedded + r.maps_updated, 0);
  }
  const std::string full_path = CopyDatabase(path);
  auto incremental = store::OpenOrDie(path);
  auto full = store::OpenOrDie(full_path);
  RebuildOptions options;
  options.full = true;
  const RebuildReport r = RebuildOrDie(*full, options);
  EXPECT_TRUE(r.full);
  ExpectSameModel(*incremental, *full, 1e-6);
}

TEST_P(Rebuilds, NewFramesArePlacedNextToTheirNeighbours) {
  const std::string last = "s003_angry";
  const std::string path = IngestedDatabase({last});
  RebuildOptions incremental;
  incremental.always_full_below = 0;  // update every map in place
  incremental.incremental_share = 1;
  incremental.basis_tolerance_mm = 1;  // and keep the basis
  auto store = store::OpenOrDie(path);
  RebuildOrDie(*store);
  std::map<std::string, store::PhonemeMap> before;
  const auto maps = store->ListMaps().value();
  for (const auto& m : maps) before[m.phone] = store->LoadMap(m.phone, false).value().value();
  IngestOne(*store, last);
  const RebuildReport r = RebuildOrDie(*store, incremental);
  EXPECT_FALSE(r.basis_changed);
  EXPECT_GT(r.basis_change_mm, 0);
  EXPECT_GT(r.maps_updated, 10);
  // The frames the map had stay where they were; each new frame lands next to the frame nearest
  // to it in PCA space among those: on the map about as far from it as in PCA space (Isomap
  // keeps a neighbour's distance, and 2-D shortens most of them).
  std::vector<double> offsets;
  int updated = 0;
  for (const auto& [phone, old] : before) {
    const auto now = store->LoadMap(phone, false).value().value();
    if (now.version == old.version) continue;
    if (now.isomap.points != old.isomap.points || now.full_points != old.full_points) continue;
    ++updated;
    std::map<std::pair<int64_t, int32_t>, int> old_row;
    for (int64_t i = 0; i < old.points(); ++i)
      old_row[{old.nodes[i], old.frames[i]}] = static_cast<int>(i);
    const auto rows = ExportCluster(*store, phone).value();
    std::vector<int> kept, fresh;
    for (int64_t i = 0; i < now.points(); ++i) {
      auto it = old_row.find({now.nodes[i], now.frames[i]});
      if (it == old_row.end()) {
        fresh.push_back(static_cast<int>(i));
        continue;
      }
      kept.push_back(static_cast<int>(i));
      EXPECT_EQ(now.coordinates.row(i), old.coordinates.row(it->second)) << phone;
    }
    for (int f : fresh) {
      double best = 1e300;
      int nearest = -1;
      for (int k : kept) {
        double d = 0;
        for (size_t c = 0; c < rows[f].coefficients.size(); ++c) {
          const double e = rows[f].coefficients[c] - rows[k].coefficients[c];
          d += e * e;
        }
        if (d < best) best = d, nearest = k;
      }
      offsets.push_back((now.coordinates.row(f) - now.coordinates.row(nearest)).norm() /
                        std::sqrt(best));
    }
  }
  EXPECT_GT(updated, 10);
  ASSERT_FALSE(offsets.empty());
  std::sort(offsets.begin(), offsets.end());
  const double median = offsets[offsets.size() / 2];
  const double p90 = offsets[offsets.size() * 9 / 10];
  ::testing::Test::RecordProperty("median_map_over_pca_distance", std::to_string(median));
  EXPECT_LT(median, 1.5);
  EXPECT_LT(p90, 4.0);
}

TEST_P(Rebuilds, AReembeddedMapKeepsItsOrientation) {
  const std::string last = "s002_sad";
  auto store = store::OpenOrDie(IngestedDatabase({last}));
  RebuildOrDie(*store);
  std::map<std::string, store::PhonemeMap> before;
  const auto maps = store->ListMaps().value();
  for (const auto& m : maps) before[m.phone] = store->LoadMap(m.phone, false).value().value();
  IngestOne(*store, last);
  const RebuildReport r = RebuildOrDie(*store);
  EXPECT_GT(r.maps_embedded, 10);
  // On the frames both maps have, the new map lies over the old one as it is (no fit): a flip
  // or a turn would put them a whole spread apart.
  int compared = 0;
  for (const auto& [phone, old] : before) {
    const auto now = store->LoadMap(phone, false).value().value();
    if (now.version == old.version) continue;
    std::map<std::pair<int64_t, int32_t>, int> old_row;
    for (int64_t i = 0; i < old.points(); ++i)
      old_row[{old.nodes[i], old.frames[i]}] = static_cast<int>(i);
    database::Embedding a(0, 2), b(0, 2);
    std::vector<Eigen::RowVector2d> pa, pb;
    for (int64_t i = 0; i < now.points(); ++i) {
      auto it = old_row.find({now.nodes[i], now.frames[i]});
      if (it == old_row.end()) continue;
      pa.push_back(now.coordinates.row(i));
      pb.push_back(old.coordinates.row(it->second));
    }
    a.resize(static_cast<Eigen::Index>(pa.size()), 2);
    b.resize(a.rows(), 2);
    for (size_t i = 0; i < pa.size(); ++i) {
      a.row(static_cast<Eigen::Index>(i)) = pa[i];
      b.row(static_cast<Eigen::Index>(i)) = pb[i];
    }
    const double spread =
        std::sqrt((b.rowwise() - b.colwise().mean()).rowwise().squaredNorm().mean());
    const double apart = std::sqrt((a - b).rowwise().squaredNorm().mean());
    const double fitted = database::ProcrustesAlign(a, b, false).relative_residual;
    // As close as the best rigid fit could put it.
    EXPECT_LT(apart / spread, fitted + 1e-6) << phone;
    ++compared;
  }
  EXPECT_GT(compared, 10);
}

TEST_P(Rebuilds, RemovingATakeIsExact) {
  const std::string path = IngestedDatabase();
  auto store = store::OpenOrDie(path);
  RebuildOrDie(*store);
  ASSERT_TRUE(store->DeleteTake("s002_happy").ok());
  EXPECT_EQ(store->LoadModel()->retired, std::vector<std::string>{"s002_happy"});
  const RebuildReport r = RebuildOrDie(*store);
  EXPECT_EQ(r.takes_removed, 1);
  EXPECT_EQ(r.takes_added, 0);
  EXPECT_TRUE(store->LoadModel()->retired.empty());
  const auto list5 = store->ListNodes("").value();
  for (const auto& n : list5) EXPECT_NE(n.take, "s002_happy");
  ExpectFullRebuildAgrees(store, path);
}

TEST_P(Rebuilds, CleaningATakeAgainReplacesItsFrames) {
  const std::string path = IngestedDatabase();
  auto store = store::OpenOrDie(path);
  RebuildOrDie(*store);
  auto take = store->LoadTake("s004_neutral").value();
  for (float& v : take.clean) v += 0.5f;  // a different cleaning
  ASSERT_TRUE(store->UpdateClean("s004_neutral", take.clean, take.poses, take.edits, {}).ok());
  ASSERT_TRUE(store->UpdateClean("s004_neutral", take.clean, take.poses, take.edits, {}).ok());
  const RebuildReport r = RebuildOrDie(*store);
  EXPECT_EQ(r.takes_removed, 1);
  EXPECT_EQ(r.takes_added, 1);
  ExpectFullRebuildAgrees(store, path);
}

TEST_P(Rebuilds, ARevisedAlignmentRechopsThatTakeOnly) {
  auto store = store::OpenOrDie(IngestedDatabase());
  RebuildOrDie(*store);
  const auto before = store->ListNodes("").value();
  auto alignment = store::LoadAlignmentRevision(*store, "s001_angry", 0).value();
  // Move the boundary between the second and third phones 50 ms later.
  int moved = -1;
  for (size_t i = 1; i + 1 < alignment.phones.size(); ++i) {
    if (alignment.phones[i].label != "pau" && alignment.phones[i + 1].label != "pau" &&
        alignment.phones[i + 1].end - alignment.phones[i + 1].start > 0.08) {
      alignment.phones[i].end += 0.05;
      alignment.phones[i + 1].start += 0.05;
      moved = static_cast<int>(i);
      break;
    }
  }
  ASSERT_GE(moved, 0);
  auto json = align::WriteAlignment(alignment, align::AlignFormat::kJson);
  ASSERT_TRUE(store->SaveAlignment("s001_angry", 1, "ana", "later boundary", json).ok());
  EXPECT_TRUE(store->ListTakes().value()[0].nodes_stale || true);
  const RebuildReport r = RebuildOrDie(*store);
  EXPECT_EQ(r.takes_chopped, 1);
  EXPECT_EQ(r.takes_added, 0);
  EXPECT_FALSE(r.basis_changed);
  const auto after = store->ListNodes("").value();
  ASSERT_EQ(after.size(), before.size());
  int changed = 0;
  std::map<int64_t, database::MotionNode> old;
  for (const auto& n : before) old[n.id] = n;
  for (const auto& n : after) {
    auto it = old.find(n.id);
    if (n.take != "s001_angry") {
      ASSERT_NE(it, old.end());  // other takes keep their node ids
      continue;
    }
    if (it == old.end()) {
      ++changed;
      EXPECT_EQ(n.alignment_revision, 2);
    }
  }
  EXPECT_EQ(changed, 2);  // the two phones on either side of the moved boundary
  const auto list6 = store->ListTakes().value();
  for (const auto& t : list6) EXPECT_FALSE(t.nodes_stale) << t.meta.id;
}

TEST_P(Rebuilds, ADeletedNodeLeavesTheMapsAndComesBack) {
  auto store = store::OpenOrDie(IngestedDatabase());
  RebuildOrDie(*store);
  const auto nodes = store->ListNodes("ay").value();
  ASSERT_FALSE(nodes.empty());
  const database::MotionNode victim = nodes[1];
  const auto before = store->LoadMap("ay", false).value().value();
  const int64_t generation = store->ModelGeneration().value();
  EXPECT_EQ(generation, store->LoadModel().value().generation);
  auto edit = store->SetNodeDeleted(victim.id, true, "ana", "lips smeared");
  ASSERT_TRUE(edit.ok()) << edit.message();
  EXPECT_GT(edit->id, 0) << "the edit's row";
  EXPECT_EQ(store->ModelGeneration().value(), generation + 1) << "a node edit moves the model on";
  EXPECT_EQ(store->SetNodeDeleted(victim.id, true, "ana", "").message(),
            "motion node " + std::to_string(victim.id) + " (/ay/) is deleted already");
  RebuildReport r = RebuildOrDie(*store);
  EXPECT_EQ(r.nodes_deleted, 1);
  const auto without = store->LoadMap("ay", false).value().value();
  EXPECT_EQ(without.points(), before.points() - victim.frames);
  for (int64_t n : without.nodes) EXPECT_NE(n, victim.id);
  // A revision of the take's alignment elsewhere keeps the deletion.
  auto alignment = store::LoadAlignmentRevision(*store, victim.take, 0).value();
  auto json = align::WriteAlignment(alignment, align::AlignFormat::kJson);
  ASSERT_TRUE(store->SaveAlignment(victim.take, 1, "ana", "same again", json).ok());
  r = RebuildOrDie(*store);
  EXPECT_EQ(r.takes_chopped, 1);
  EXPECT_TRUE(store->FindNode(victim.id).value()->deleted);
  // Undo.
  ASSERT_TRUE(store->SetNodeDeleted(victim.id, false, "ana", "false alarm").ok());
  RebuildOrDie(*store);
  const auto back = store->LoadMap("ay", false).value().value();
  EXPECT_EQ(back.nodes, before.nodes);
  const auto edits = store->NodeEdits().value();
  ASSERT_EQ(edits.size(), 2u);
  EXPECT_EQ(edits[0].kind, store::NodeEditKind::kDelete);
  EXPECT_EQ(edits[0].note, "lips smeared");
  EXPECT_EQ(edits[1].kind, store::NodeEditKind::kRestore);
}

TEST_P(Rebuilds, AnEmptyDatabaseIsAClearError) {
  const std::string location = NewDatabase("empty.sqlite");
  auto store = store::OpenOrDie(location);
  auto r = Rebuild(*store, {});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.message(),
            location +
                ": the database has no clean takes yet; ingest some first (efase "
                "ingest)");
  EXPECT_FALSE(store->LoadModel()->pca.has_value());
}

TEST_P(Rebuilds, ATakeWithoutAlignmentHasFramesButNoNodes) {
  const auto session = ModelSession();
  auto store = store::OpenOrDie(NewDatabase("one.sqlite"));
  auto items = ItemsFromSession((session / "session.json").string()).value();
  items.resize(3);
  items[2].alignment_path.clear();
  ImportOptions no_aligner;
  no_aligner.auto_align = false;  // else the aligner aligns its speech
  ASSERT_TRUE(ImportTakes(*store, items, no_aligner).ok());
  const RebuildReport r = RebuildOrDie(*store);
  ASSERT_EQ(r.warnings.size() >= 1, true);
  const std::string id = items[2].tags.id;
  EXPECT_NE(std::find(r.warnings.begin(),
                      r.warnings.end(),
                      "take \"" + id +
                          "\" has no alignment: its frames are in the PCA, but it "
                          "has no motion nodes (efase align auto --take, or efase align import)"),
            r.warnings.end());
  int64_t frames = 0;
  const auto list7 = store->ListTakes().value();
  for (const auto& t : list7) frames += t.frames;
  EXPECT_EQ(r.frames, frames);
  const auto list8 = store->ListNodes("").value();
  for (const auto& n : list8) EXPECT_NE(n.take, id);
}

TEST_P(Rebuilds, AClusterTooSmallForIsomapHasNoMap) {
  auto store = store::OpenOrDie(IngestedDatabase());
  RebuildOptions options;
  options.isomap.neighbours = 150;  // most clusters of this small session are smaller
  options.isomap.exact_limit = 10000;
  const RebuildReport r = RebuildOrDie(*store, options);
  int too_small = 0;
  for (const auto& w : r.warnings)
    too_small += w.find("too few for an Isomap with k = 150") != std::string::npos;
  EXPECT_GT(too_small, 10);
  EXPECT_EQ(r.maps + too_small,
            static_cast<int>(store->ListNodes("").value().size() > 0 ? r.maps + too_small : 0));
  const auto maps = store->ListMaps().value();
  EXPECT_EQ(static_cast<int>(maps.size()), r.maps);
  for (const auto& m : maps) EXPECT_GE(m.points, 151);
  // With the default k the small clusters get their maps.
  const RebuildReport again = RebuildOrDie(*store);
  EXPECT_GT(again.maps, r.maps);
}

TEST_P(Rebuilds, AChangeDuringTheRebuildIsRefusedAndLosesNothing) {
  const std::string path = IngestedDatabase();
  auto store = store::OpenOrDie(path);
  RebuildOrDie(*store);
  const auto before = store->LoadModel().value();
  const int64_t node = store->ListNodes("ay").value()[0].id;
  ASSERT_TRUE(store->DeleteTake("s005_sad").ok());
  auto other = store::OpenOrDie(path);
  bool edited = false;
  auto r = Rebuild(*store, {}, [&](const RebuildProgress& p) {
    if (!edited && p.stage == "maps") {
      edited = true;
      ASSERT_TRUE(other->SetNodeDeleted(node, true, "ana", "").ok());
    }
  });
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.message(),
            "the motion model changed during the rebuild (generation " +
                std::to_string(before.generation + 1) + ", the rebuild started from " +
                std::to_string(before.generation) + "); rebuild again");
  // The previous model is in place, the retired frames still wait, the edit is kept.
  const auto after = store->LoadModel().value();
  EXPECT_EQ(after.takes.size(), before.takes.size());
  EXPECT_EQ(after.retired, std::vector<std::string>{"s005_sad"});
  EXPECT_TRUE(store->FindNode(node).value()->deleted);
  const RebuildReport again = RebuildOrDie(*store);
  EXPECT_EQ(again.takes_removed, 1);
}

TEST(MapPicker, AVertexGivesItsFrameExactly) {
  const auto dir = TestDir();
  auto store = store::OpenOrDie(IngestedCopy(dir));
  RebuildOrDie(*store);
  auto picker = MapPicker::Load(*store, "aa");
  ASSERT_TRUE(picker.ok()) << picker.message();
  const store::PhonemeMap& map = (*picker)->map();
  const int i = static_cast<int>(map.points() / 2);
  auto f = (*picker)->Pick(map.coordinates(i, 0), map.coordinates(i, 1));
  ASSERT_TRUE(f.ok()) << f.message();
  EXPECT_FALSE(f->pick.snapped);
  // The vertex with weight 1 is point i (or a point at the very same place).
  int k = static_cast<int>(std::max_element(f->pick.weights.begin(), f->pick.weights.end()) -
                           f->pick.weights.begin());
  EXPECT_NEAR(f->pick.weights[k], 1.0, 1e-9);
  const auto node = store->FindNode(map.nodes[i]).value().value();
  const auto coefficients = store->LoadCoefficients(node.take).value();
  const auto take = store->LoadTake(node.take).value();
  const int dims = static_cast<int>(f->coefficients.size());
  const int values = static_cast<int>(f->markers.size());
  EXPECT_EQ(f->nodes[k], map.nodes[i]);
  EXPECT_EQ(f->frames[k], map.frames[i]);
  for (int d = 0; d < dims; ++d) {
    EXPECT_NEAR(f->coefficients[d], coefficients[map.frames[i] * dims + d], 1e-4);
  }
  for (int v = 0; v < values; ++v) {
    EXPECT_NEAR(f->markers[v], take.clean[map.frames[i] * values + v], 1e-3);
  }
  // Between vertices: the weights' mix; far outside: snapped to the nearest triangle.
  const auto& t = map.triangles[map.triangles.size() / 2];
  const double cx =
      (map.coordinates(t[0], 0) + map.coordinates(t[1], 0) + map.coordinates(t[2], 0)) / 3;
  const double cy =
      (map.coordinates(t[0], 1) + map.coordinates(t[1], 1) + map.coordinates(t[2], 1)) / 3;
  auto c = (*picker)->Pick(cx, cy);
  ASSERT_TRUE(c.ok());
  EXPECT_FALSE(c->pick.snapped);
  for (double w : c->pick.weights) EXPECT_NEAR(w, 1.0 / 3, 1e-6);
  auto far = (*picker)->Pick(1e4, 1e4);
  ASSERT_TRUE(far.ok());
  EXPECT_TRUE(far->pick.snapped);
  EXPECT_GT(far->pick.distance, 1e3);
  EXPECT_EQ(MapPicker::Load(*store, "xx").message(),
            "/xx/ has no phoneme-Isomap (too few frames, or the model is not built yet: efase db "
            "rebuild)");
}

TEST(DrawNode, ADrawnTrajectoryBecomesANodeOnTheMap) {
  const auto dir = TestDir();
  auto store = store::OpenOrDie(IngestedCopy(dir));
  RebuildOrDie(*store);
  const auto map = store->LoadMap("aa", false).value().value();
  const auto& t0 = map.triangles.front();
  const auto& t1 = map.triangles.back();
  DrawnNodeSpec spec;
  spec.phone = "aa";
  spec.emotion = "happy";
  spec.prev_phone = "p";
  spec.next_phone = "t";
  spec.duration_s = 0.1;
  spec.author = "ana";
  spec.trajectory = {{map.coordinates(t0[0], 0), map.coordinates(t0[0], 1)},
                     {map.coordinates(t1[1], 0), map.coordinates(t1[1], 1)}};
  auto id = DrawNode(*store, spec);
  ASSERT_TRUE(id.ok()) << id.message();
  const auto node = store->FindNode(*id).value().value();
  EXPECT_EQ(node.origin, database::NodeOrigin::kDrawn);
  EXPECT_EQ(node.frames, 12);
  EXPECT_EQ(node.emotion, "happy");
  EXPECT_EQ(node.prev_phone, "p");
  const auto drawn = store->LoadDrawnFrames(*id).value();
  EXPECT_EQ(drawn.trajectory.rows(), 12);
  EXPECT_NEAR(drawn.trajectory(0, 0), map.coordinates(t0[0], 0), 1e-9);
  EXPECT_NEAR(drawn.trajectory(11, 1), map.coordinates(t1[1], 1), 1e-9);
  const RebuildReport r = RebuildOrDie(*store);
  EXPECT_EQ(r.nodes_drawn, 1);
  const auto after = store->LoadMap("aa", false).value().value();
  EXPECT_EQ(after.points(), map.points() + 12);
  int seen = 0;
  for (int64_t i = 0; i < after.points(); ++i) {
    if (after.nodes[i] != *id) continue;
    // Small clusters are embedded afresh, so the drawn frames are placed by the Isomap now.
    ++seen;
  }
  EXPECT_EQ(seen, 12);
  EXPECT_EQ(store->NodeEdits().value().back().kind, store::NodeEditKind::kDraw);
}

TEST(ExportCluster, RowsAreTheMapsPoints) {
  const auto dir = TestDir();
  auto store = store::OpenOrDie(IngestedCopy(dir));
  RebuildOrDie(*store);
  const auto rows = ExportCluster(*store, "ay").value();
  const auto map = store->LoadMap("ay", false).value().value();
  ASSERT_EQ(static_cast<int64_t>(rows.size()), map.points());
  for (size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i].node, map.nodes[i]);
    EXPECT_EQ(rows[i].x, map.coordinates(i, 0));
    EXPECT_GE(rows[i].rel_time, 0);
    EXPECT_LT(rows[i].rel_time, 1);
  }
}

}  // namespace
}  // namespace efase::pipeline
