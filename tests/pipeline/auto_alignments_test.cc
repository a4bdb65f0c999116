// Takes aligned automatically: at ingest (session, folder with the sentence beside each take, a
// watch folder, a stopped recording) and on request (AutoAlignTakes, `efase align auto --db`).

#include "pipeline/auto_alignments.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "align/boundary_accuracy.h"
#include "align/festival_labels.h"
#include "align/formats.h"
#include "devices/c3d_reader.h"
#include "sim/session.h"

#include "pipeline/folder_ingest.h"
#include "pipeline/importer.h"
#include "store/alignments.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::pipeline {
namespace {

namespace fs = std::filesystem;

// A session as a real stage delivers it (markers, speech, text; no alignment) in the neutral and
// happy emotions, generated into the test program's temporary folder `name`.
fs::path GenerateTwoEmotionSession(const std::string& name, int sentences, uint64_t seed) {
  const fs::path d = testing::ProcessTempDir(name);
  fs::remove_all(d);
  sim::SessionOptions o;
  o.out_dir = d.string();
  o.sentences = sentences;
  o.seed = seed;
  o.emotions = {devices::Emotion::kNeutral, devices::Emotion::kHappy};
  EXPECT_TRUE(sim::GenerateSession(o).ok());
  return d;
}

// 1 sentence in two emotions, generated once for this test program.
const fs::path& PlainSession() {
  static const fs::path dir = GenerateTwoEmotionSession("plain_session", 1, 3);
  return dir;
}

std::unique_ptr<store::Store> NewStore(const std::string& name) {
  Result<std::unique_ptr<store::Store>> store =
      store::Store::Open((testing::CreateTestDir() / name).string());
  EXPECT_TRUE(store.ok()) << store.message();
  return std::move(store).value();
}

std::vector<align::Interval> TruthOf(const std::string& take,
                                     const fs::path& session = PlainSession()) {
  std::ifstream in(session / "truth" / (take + ".lab"));
  std::stringstream text;
  text << in.rdbuf();
  std::vector<align::Problem> problems;
  return align::ParseFestivalLabels(text.str(), problems).value();
}

// Revision 1 of `take` is the aligner's, with confidences, near the simulator's truth.
void ExpectAlignedAutomatically(store::Store& store, const std::string& take) {
  SCOPED_TRACE(take);
  const std::vector<store::AlignmentRevision> history = store.AlignmentHistory(take).value();
  ASSERT_EQ(history.size(), 1u);
  EXPECT_EQ(history[0].author, kAutoAlignAuthor);
  EXPECT_THAT(history[0].description, HasSubstr("mean confidence"));
  const align::Alignment a = store::LoadAlignmentRevision(store, take).value();
  ASSERT_FALSE(a.phones.empty());
  for (const align::Interval& p : a.phones) EXPECT_TRUE(p.confidence.has_value()) << p.label;
  EXPECT_FALSE(a.words.empty());
  align::BoundaryErrors errors;
  align::CompareBoundaries(TruthOf(take), a.phones, errors);
  std::vector<double> all = errors.between_phones_ms;
  all.insert(all.end(), errors.next_to_silence_ms.begin(), errors.next_to_silence_ms.end());
  const align::AccuracySummary s = align::Summarize(all);
  EXPECT_GE(s.boundaries, errors.reference_boundaries - 3) << align::FormatSummary(s);
  EXPECT_GE(s.within_50, 0.85) << align::FormatSummary(s);
  bool logged = false;
  const std::vector<store::LogEntry> log = store.TakeLog(take).value();
  for (const store::LogEntry& e : log) {
    logged = logged || (e.step == "alignment" && e.message.find("aligned automatically") == 0);
  }
  EXPECT_TRUE(logged);
}

TEST(IngestAligns, ASessionWithSpeechAndTextButNoAlignment) {
  std::unique_ptr<store::Store> store = NewStore("db.sqlite");
  const std::vector<ImportItem> items =
      ItemsFromSession((PlainSession() / "session.json").string()).value();
  for (const ImportItem& item : items) EXPECT_TRUE(item.alignment_path.empty());
  const ImportReport report = ImportTakes(*store, items, {}).value();
  EXPECT_EQ(report.ingested, 2);
  EXPECT_EQ(report.auto_aligned, 2);
  EXPECT_GT(report.align_s, 0);
  for (const ImportOutcome& o : report.takes) {
    EXPECT_EQ(o.alignment.rfind("aligned automatically (revision 1)", 0), 0u) << o.alignment;
    ExpectAlignedAutomatically(*store, o.id);
  }
}

TEST(IngestAligns, AFolderWithTheSentenceBesideEachTake) {
  const fs::path folder = testing::CreateTestDir() / "stage";
  fs::create_directories(folder);
  for (const char* take : {"s001_neutral", "s001_happy"}) {
    for (const char* ext : {".c3d", ".wav"}) {
      fs::copy_file(PlainSession() / "takes" / (std::string(take) + ext),
                    folder / (std::string(take) + ext));
    }
  }
  // One take with its sentence beside it (over two lines); the other's C3D carries its text.
  const std::string text =
      ItemsFromSession((PlainSession() / "session.json").string())->front().tags.text;
  const size_t space = text.find(' ');
  std::ofstream(folder / "s001_neutral.txt")
      << text.substr(0, space) << "\n  " << text.substr(space + 1) << "\n";
  const std::vector<ImportItem> items = ItemsFromFolder(folder.string()).value();
  ASSERT_EQ(items.size(), 2u);
  std::unique_ptr<store::Store> store = NewStore("db.sqlite");
  const ImportReport report = ImportTakes(*store, items, {}).value();
  EXPECT_EQ(report.auto_aligned, 2);
  EXPECT_EQ(items[1].tags.text, text);  // items in name order: s001_happy, s001_neutral
  ExpectAlignedAutomatically(*store, "s001_neutral");
  ExpectAlignedAutomatically(*store, "s001_happy");
}

TEST(IngestAligns, ATextThatDoesNotMatchIngestsTheTakeWithoutAnAlignment) {
  std::vector<ImportItem> items =
      ItemsFromSession((PlainSession() / "session.json").string()).value();
  items.resize(1);
  items[0].tags.text =
      "Please call Stella and ask her to bring these things with her from the store.";
  std::unique_ptr<store::Store> store = NewStore("db.sqlite");
  const ImportReport report = ImportTakes(*store, items, {}).value();
  EXPECT_EQ(report.ingested, 1);
  EXPECT_EQ(report.auto_aligned, 0);
  EXPECT_EQ(report.not_auto_aligned, 1);
  EXPECT_THAT(report.takes[0].alignment, HasSubstr("does not match the text"))
      << report.takes[0].alignment;
  EXPECT_TRUE(store->AlignmentHistory(items[0].tags.id)->empty());
  bool logged = false;
  const std::vector<store::LogEntry> log = store->TakeLog(items[0].tags.id).value();
  for (const store::LogEntry& e : log) {
    logged = logged || e.message.find("not aligned automatically") == 0;
  }
  EXPECT_TRUE(logged);
}

TEST(IngestAligns, TheWatchFolderWithATxtCompanion) {
  const fs::path folder = testing::CreateTestDir() / "watched";
  fs::create_directories(folder);
  std::unique_ptr<store::Store> store = NewStore("db.sqlite");
  FolderIngestOptions options;
  options.folder.dir = folder.string();
  options.folder.settle_s = 0.05;
  Result<std::unique_ptr<FolderIngest>> ingest = FolderIngest::Start(*store, options);
  ASSERT_TRUE(ingest.ok()) << ingest.message();
  const std::string text =
      ItemsFromSession((PlainSession() / "session.json").string())->front().tags.text;
  std::ofstream(folder / "take1.txt") << text << "\n";
  fs::copy_file(PlainSession() / "takes" / "s001_neutral.wav", folder / "take1.wav");
  fs::copy_file(PlainSession() / "takes" / "s001_neutral.c3d", folder / "take1.c3d");
  int ingested = 0;
  for (int round = 0; round < 20 && ingested == 0; ++round) {
    Result<std::optional<FolderIngestEvent>> event = (*ingest)->Next(0.5);
    ASSERT_TRUE(event.ok()) << event.message();
    if (event->has_value() && (*event)->outcome.what == ImportOutcome::What::kIngested) {
      ++ingested;
      EXPECT_EQ((*event)->outcome.alignment.rfind("aligned automatically", 0), 0u)
          << (*event)->outcome.alignment;
    }
  }
  ASSERT_EQ(ingested, 1);
  const std::vector<store::AlignmentRevision> history = store->AlignmentHistory("take1").value();
  ASSERT_EQ(history.size(), 1u);
  EXPECT_EQ(history[0].author, kAutoAlignAuthor);
}

TEST(IngestAligns, AStoppedRecordingWithTheSentenceTheTechnicianTyped) {
  std::unique_ptr<store::Store> store = NewStore("db.sqlite");
  devices::Take take =
      devices::ReadC3dFile((PlainSession() / "takes" / "s001_happy.c3d").string()).value();
  const std::string text = take.meta.text;
  ASSERT_FALSE(text.empty());
  devices::TakeMetadata meta;
  meta.id = "live1";
  meta.text = text;  // what the technician typed
  meta.rate_hz = take.meta.rate_hz;
  const int64_t id = store->BeginRecording(meta, take.layout).value();
  ASSERT_TRUE(store->AppendRecordingFrames(id, take.xyz.data(), take.frames()).ok());
  ASSERT_TRUE(store->SetRecordingState(id, store::RecordingState::kStopped).ok());
  std::ifstream in(PlainSession() / "takes" / "s001_happy.wav", std::ios::binary);
  std::vector<uint8_t> wav((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const ImportOutcome o =
      ImportRecording(*store, id, {}, {{store::AttachmentKind::kAudio, "live1.wav", wav}}).value();
  EXPECT_EQ(o.what, ImportOutcome::What::kIngested);
  EXPECT_EQ(o.alignment.rfind("aligned automatically (revision 1)", 0), 0u) << o.alignment;
  const std::vector<store::AlignmentRevision> history = store->AlignmentHistory("live1").value();
  ASSERT_EQ(history.size(), 1u);
  EXPECT_EQ(history[0].author, kAutoAlignAuthor);
  // The review list has it, with its least confident phone.
  const std::vector<ReviewEntry> review = ReviewOrder(*store).value();
  ASSERT_EQ(review.size(), 1u);
  EXPECT_EQ(review[0].take, "live1");
  EXPECT_GT(review[0].phones, 10);
  EXPECT_LE(review[0].confidence, review[0].mean_confidence);
}

TEST(ReviewOrder, LeastConfidentFirstAndOnlyTakesWithConfidences) {
  std::unique_ptr<store::Store> store = NewStore("db.sqlite");
  ASSERT_TRUE(
      ImportTakes(*store, ItemsFromSession((PlainSession() / "session.json").string()).value(), {})
          .ok());
  std::vector<ReviewEntry> review = ReviewOrder(*store).value();
  ASSERT_EQ(review.size(), 2u);
  EXPECT_LE(review[0].confidence, review[1].confidence);
  // A linguist's import (no confidences) takes its take off the list.
  const std::string take = review[0].take;
  ASSERT_TRUE(store::ImportAlignmentFile(
                  *store, take, (PlainSession() / "truth" / (take + ".lab")).string(), "ana")
                  .ok());
  review = ReviewOrder(*store).value();
  ASSERT_EQ(review.size(), 1u);
  EXPECT_NE(review[0].take, take);
}

TEST(AutoAlignTakes, LeavesAPersonsRevisionUnlessForcedAndWritesNothingUnchanged) {
  std::unique_ptr<store::Store> store = NewStore("db.sqlite");
  ASSERT_TRUE(
      ImportTakes(*store, ItemsFromSession((PlainSession() / "session.json").string()).value(), {})
          .ok());
  // Again: the aligner finds what revision 1 holds, and writes nothing.
  AutoAlignReport again = AutoAlignTakes(*store, {"s001_neutral", "s001_happy"}, {}).value();
  EXPECT_EQ(again.aligned, 0);
  EXPECT_EQ(again.left, 2);
  EXPECT_EQ(again.takes[0].message, "unchanged since revision 1");
  // A linguist's correction is left as it is ...
  const fs::path truth = PlainSession() / "truth" / "s001_happy.lab";
  ASSERT_TRUE(store::ImportAlignmentFile(*store, "s001_happy", truth.string(), "ana").ok());
  AutoAlignReport left = AutoAlignTakes(*store, {"s001_happy"}, {}).value();
  EXPECT_EQ(left.left, 1);
  EXPECT_THAT(left.takes[0].message, HasSubstr("revision 2 is by ana")) << left.takes[0].message;
  EXPECT_EQ(store->AlignmentHistory("s001_happy")->size(), 2u);
  // ... unless forced: revision 3 by the aligner, on top of hers.
  AutoAlignTakesOptions force;
  force.force = true;
  AutoAlignReport forced = AutoAlignTakes(*store, {"s001_happy"}, force).value();
  EXPECT_EQ(forced.aligned, 1);
  EXPECT_EQ(forced.takes[0].revision, 3);
  const std::vector<store::AlignmentRevision> history =
      store->AlignmentHistory("s001_happy").value();
  EXPECT_EQ(history.back().author, kAutoAlignAuthor);
  EXPECT_EQ(history.back().parent, 2);
  // Another text for the speech fails that take and writes nothing.
  AutoAlignTakesOptions wrong;
  wrong.text = "Please call Stella and ask her to bring these things with her from the store.";
  AutoAlignReport failed = AutoAlignTakes(*store, {"s001_neutral"}, wrong).value();
  EXPECT_EQ(failed.failed, 1);
  EXPECT_THAT(failed.takes[0].message, HasSubstr("does not match"));
  EXPECT_EQ(store->AlignmentHistory("s001_neutral")->size(), 1u);
  // --text names one take; an unknown take is an error.
  EXPECT_FALSE(AutoAlignTakes(*store, {"s001_neutral", "s001_happy"}, wrong).ok());
  EXPECT_FALSE(AutoAlignTakes(*store, {"nope"}, {}).ok());
}

TEST(AlignTakeSpeech, CutsTrailingSilenceAtTheTakesEndAndRefusesSpeechPastIt) {
  std::ifstream in(PlainSession() / "takes" / "s001_neutral.wav", std::ios::binary);
  const std::vector<uint8_t> wav((std::istreambuf_iterator<char>(in)),
                                 std::istreambuf_iterator<char>());
  const std::string text =
      ItemsFromSession((PlainSession() / "session.json").string())->front().tags.text;
  const align::Pronunciation p = align::Pronounce(text).value();
  const std::vector<align::Interval> truth = TruthOf("s001_neutral");
  // The take's markers end 60 ms into the final silence: the alignment ends there.
  const double speech_end = truth[truth.size() - 2].end;
  Result<TakeAutoAlignment> fitted = AlignTakeSpeech(wav, p, speech_end + 0.06);
  ASSERT_TRUE(fitted.ok()) << fitted.message();
  EXPECT_DOUBLE_EQ(fitted->alignment.phones.back().end, speech_end + 0.06);
  // Markers that stop in the middle of the last word: refused.
  Result<TakeAutoAlignment> cut = AlignTakeSpeech(wav, p, speech_end - 0.2);
  ASSERT_FALSE(cut.ok());
  EXPECT_THAT(cut.message(), HasSubstr("goes on after the take's markers end")) << cut.message();
}

// Four sentences in two emotions (8 takes), generated once for this test program.
const fs::path& TaughtSession() {
  static const fs::path dir = GenerateTwoEmotionSession("taught_session", 4, 11);
  return dir;
}

// Mean boundary error (ms) of revision `revision` of each take against the simulator's truth.
double MeanErrorMs(store::Store& store,
                   const fs::path& session,
                   const std::vector<std::string>& takes,
                   int64_t revision) {
  align::BoundaryErrors errors;
  for (const std::string& take : takes) {
    std::ifstream in(session / "truth" / (take + ".lab"));
    std::stringstream text;
    text << in.rdbuf();
    std::vector<align::Problem> problems;
    const std::vector<align::Interval> truth =
        align::ParseFestivalLabels(text.str(), problems).value();
    align::CompareBoundaries(
        truth, store::LoadAlignmentRevision(store, take, revision).value().phones, errors);
  }
  std::vector<double> all = errors.between_phones_ms;
  all.insert(all.end(), errors.next_to_silence_ms.begin(), errors.next_to_silence_ms.end());
  return align::Summarize(all).mean_ms;
}

TEST(BoundaryCorrections, LearnedFromTakesAPersonCorrectedAndUsedAtIngestAndOnRequest) {
  std::unique_ptr<store::Store> store = NewStore("db.sqlite");
  std::vector<ImportItem> neutral, happy;
  std::vector<ImportItem> items =
      ItemsFromSession((TaughtSession() / "session.json").string()).value();
  for (ImportItem& item : items) {
    (item.tags.emotion == devices::Emotion::kHappy ? happy : neutral).push_back(std::move(item));
  }
  ASSERT_EQ(neutral.size(), 4u);
  ASSERT_EQ(happy.size(), 4u);
  const ImportReport first = ImportTakes(*store, neutral, {}).value();
  EXPECT_EQ(first.auto_aligned, 4);
  EXPECT_EQ(first.alignment_corrections, "");  // nobody corrected anything yet
  std::vector<std::string> corrected, others;
  for (const ImportOutcome& o : first.takes) {
    (corrected.size() < 3 ? corrected : others).push_back(o.id);
  }

  // Two corrected takes teach nothing yet; three do.
  for (size_t i = 0; i < corrected.size(); ++i) {
    EXPECT_TRUE(LearnBoundaryCorrections(*store).value().empty());
    const fs::path truth = TaughtSession() / "truth" / (corrected[i] + ".lab");
    ASSERT_TRUE(store::ImportAlignmentFile(*store, corrected[i], truth.string(), "ana").ok());
  }
  const align::BoundaryCorrections learned = LearnBoundaryCorrections(*store).value();
  EXPECT_EQ(learned.takes(), 3);
  EXPECT_GT(learned.examples(), 50);

  // Ingest of the rest of the session uses them: closer to the truth than the aligner alone.
  const ImportReport second = ImportTakes(*store, happy, {}).value();
  EXPECT_EQ(second.auto_aligned, 4);
  EXPECT_THAT(second.alignment_corrections, HasSubstr("of 3 takes a person corrected"))
      << second.alignment_corrections;
  std::vector<std::string> happy_ids;
  for (const ImportOutcome& o : second.takes) {
    happy_ids.push_back(o.id);
    EXPECT_THAT(store->AlignmentHistory(o.id)->front().description,
                HasSubstr("boundary corrections"));
  }
  AutoAlignTakesOptions plain;
  plain.learn_corrections = false;
  plain.force = true;
  const AutoAlignReport untaught = AutoAlignTakes(*store, happy_ids, plain).value();
  EXPECT_EQ(untaught.aligned, 4);
  EXPECT_EQ(untaught.corrections, "no boundary corrections (not asked for)");
  const double taught_ms = MeanErrorMs(*store, TaughtSession(), happy_ids, 1);
  const double untaught_ms = MeanErrorMs(*store, TaughtSession(), happy_ids, 2);
  EXPECT_LT(taught_ms, untaught_ms - 2) << taught_ms << " ms taught, " << untaught_ms << " ms not";

  // On request: the takes a person corrected are left, the others aligned with the corrections.
  const AutoAlignReport again = AutoAlignTakes(*store, {corrected[0], others[0]}, {}).value();
  EXPECT_EQ(again.left, 1);
  EXPECT_EQ(again.aligned, 1);
  EXPECT_THAT(again.corrections, HasSubstr("3 takes")) << again.corrections;
  EXPECT_THAT(again.takes[1].message, HasSubstr("boundary corrections learned from"))
      << again.takes[1].message;
  EXPECT_LT(MeanErrorMs(*store, TaughtSession(), {others[0]}, 2),
            MeanErrorMs(*store, TaughtSession(), {others[0]}, 1));
}

TEST(BoundaryCorrections, APersonCorrectingTaughtRevisionsTeachesTheWholeOffset) {
  // Half the session aligned as the aligner comes and three of its takes corrected; the other
  // half aligned with what those teach and three of its takes corrected too. The taught
  // revisions were moved by the corrections, so what their correction teaches is taken from
  // where the frames put each boundary: the same habits again, not what the first corrections
  // left over.
  std::unique_ptr<store::Store> store = NewStore("db.sqlite");
  std::vector<ImportItem> neutral, happy;
  std::vector<ImportItem> items =
      ItemsFromSession((TaughtSession() / "session.json").string()).value();
  for (ImportItem& item : items)
    (item.tags.emotion == devices::Emotion::kHappy ? happy : neutral).push_back(std::move(item));
  auto correct_three = [&](const ImportReport& report) {
    for (size_t i = 0; i < 3; ++i) {
      const std::string& take = report.takes[i].id;
      const fs::path truth = TaughtSession() / "truth" / (take + ".lab");
      ASSERT_TRUE(store::ImportAlignmentFile(*store, take, truth.string(), "ana").ok());
    }
  };
  correct_three(ImportTakes(*store, neutral, {}).value());
  const align::BoundaryCorrections first = LearnBoundaryCorrections(*store).value();
  ASSERT_EQ(first.takes(), 3);
  EXPECT_TRUE(first.TeachesPauses());
  const ImportReport taught = ImportTakes(*store, happy, {}).value();
  ASSERT_THAT(taught.alignment_corrections, HasSubstr("of 3 takes"))
      << taught.alignment_corrections;
  correct_three(taught);
  const align::BoundaryCorrections both = LearnBoundaryCorrections(*store).value();
  ASSERT_EQ(both.takes(), 6);
  // Over the boundaries of the corrected takes, the offsets learned from all six stay near those
  // learned from the first three (the taught takes alone would teach about nothing otherwise).
  double size = 0, change = 0;
  for (const ImportOutcome& o : taught.takes) {
    std::vector<align::BoundaryExample> pairs;
    const std::vector<align::Interval> truth = TruthOf(o.id, TaughtSession());
    align::BoundaryCorrections::AddExamples(
        store::LoadAlignmentRevision(*store, o.id, 1).value().phones, truth, pairs);
    for (const align::BoundaryExample& e : pairs) {
      size += std::fabs(first.Offset(e.left, e.right));
      change += std::fabs(both.Offset(e.left, e.right) - first.Offset(e.left, e.right));
    }
  }
  EXPECT_GT(size, 0);
  EXPECT_LT(change, 0.35 * size) << change << " s changed of " << size << " s";
}

}  // namespace
}  // namespace efase::pipeline
