// The alignment editor's revisions on a real server over loopback: saving and restoring with
// validation and the conflict check, the event and the rebuild that follow, and alignment files
// parsed, written and exported.

#include "preview/editor_routes.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <fstream>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "align/formats.h"
#include "align/json_alignment.h"
#include "align/phone_set.h"
#include "preview/alignment_edit.h"

#include "store/store.h"
#include "tests/preview/preview_fixture.h"
#include "tests/support/matchers.h"
#include "tests/support/model_fixture.h"
#include "tests/support/test_support.h"

namespace efase::preview {
namespace {

using nlohmann::json;

constexpr const char* kTake = "s002_sad";

align::Alignment AlignmentOf(const json& object) {
  std::vector<align::Problem> problems;
  Result<align::Alignment> a = align::ParseJsonAlignment(object.dump(), problems);
  EXPECT_TRUE(a.ok()) << a.message();
  EXPECT_TRUE(problems.empty()) << align::FormatProblems("", problems);
  return a.ok() ? std::move(a).value() : align::Alignment();
}

void ExpectSamePhones(const align::Alignment& a, const align::Alignment& b, double tolerance) {
  ASSERT_EQ(a.phones.size(), b.phones.size());
  for (size_t i = 0; i < a.phones.size(); ++i) {
    EXPECT_EQ(a.phones[i].label, b.phones[i].label) << i;
    EXPECT_NEAR(a.phones[i].start, b.phones[i].start, tolerance) << i;
    EXPECT_NEAR(a.phones[i].end, b.phones[i].end, tolerance) << i;
  }
}

// `alignment` with the boundary between phones `k` and k + 1 moved 10 ms later.
json MoveBoundary(json alignment, size_t k) {
  json& phones = alignment["phones"];
  const double t = phones[k]["end"].get<double>() + 0.01;
  phones[k]["end"] = t;
  phones[k + 1]["start"] = t;
  return alignment;
}

// A phone whose successor lasts longer than 30 ms, so its end may move 10 ms later.
size_t MovablePhone(const json& alignment) {
  const json& phones = alignment["phones"];
  for (size_t k = 1; k + 1 < phones.size(); ++k) {
    if (phones[k + 1]["end"].get<double>() - phones[k + 1]["start"].get<double>() > 0.03) return k;
  }
  ADD_FAILURE() << "no phone to move";
  return 0;
}

TEST(EditorRoutes, SavesAndRestoresRevisions) {
  const std::string db = CopyOfDatabase(pipeline::TestDir());
  auto server = StartOn(db);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  c.set_read_timeout(60, 0);
  const std::string take = std::string("/api/takes/") + kTake;
  const json first = Json(c.Get(take + "/alignment"));
  const int64_t base = first["revision"];
  ASSERT_GE(base, 1);
  EXPECT_TRUE(first.contains("parent"));
  const json moved = MoveBoundary(first["alignment"], MovablePhone(first["alignment"]));

  EventReader events(server->port(), "alignment");
  const json request = {
      {"base", base}, {"author", "ana"}, {"description", "moved a boundary"}, {"alignment", moved}};
  auto r = PostJson(c, take + "/alignment", request);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 201) << r->body;
  const json saved = json::parse(r->body);
  EXPECT_EQ(saved["take"], kTake);
  EXPECT_EQ(saved["revision"], base + 1);
  EXPECT_EQ(saved["parent"], base);
  EXPECT_TRUE(saved["job"].is_number_integer());
  ExpectSamePhones(AlignmentOf(saved["alignment"]), AlignmentOf(moved), 0);
  const json event = events.Data();
  ASSERT_TRUE(event.is_object()) << "no alignment event";
  EXPECT_EQ(event["take"], kTake);
  EXPECT_EQ(event["revision"], base + 1);
  EXPECT_EQ(event["author"], "ana");
  EXPECT_EQ(event["description"], "moved a boundary");
  {
    // The database holds exactly what was sent.
    auto store = store::OpenOrDie(db);
    Result<std::optional<store::AlignmentRevision>> stored = store->LoadAlignment(kTake);
    ASSERT_TRUE(stored.ok() && stored->has_value()) << stored.message();
    EXPECT_EQ((*stored)->revision, base + 1);
    EXPECT_EQ((*stored)->author, "ana");
    std::vector<align::Problem> problems;
    ExpectSamePhones(
        align::ParseJsonAlignment((*stored)->alignment, problems).value(), AlignmentOf(moved), 0);
  }
  const json history = Json(c.Get(take + "/alignments"));
  EXPECT_EQ(history["take"], kTake);
  EXPECT_EQ(history["latest"], base + 1);
  ASSERT_EQ(history["revisions"].size(), static_cast<size_t>(base + 1));
  EXPECT_TRUE(history["revisions"][0]["parent"].is_null());
  EXPECT_EQ(history["revisions"][base]["parent"], base);
  EXPECT_EQ(history["revisions"][base]["description"], "moved a boundary");
  const json revision = Json(c.Get(take + "/alignments/" + std::to_string(base + 1)));
  EXPECT_EQ(revision["alignment"], saved["alignment"]);
  EXPECT_EQ(revision["parent"], base);

  // A second save from the old base: refused with the latest, which is the first save.
  json stale = request;
  stale["description"] = "a later edit of the same revision";
  auto conflict = PostJson(c, take + "/alignment", stale);
  ExpectError(conflict, 409, "revision " + std::to_string(base + 1));
  EXPECT_EQ(json::parse(conflict->body)["latest"], revision);

  // Restoring the revision before: a new revision on top, with its alignment.
  auto restored = PostJson(c,
                           take + "/alignments/" + std::to_string(base) + "/restore",
                           {{"base", base + 1}, {"author", "ana"}});
  ASSERT_TRUE(restored);
  ASSERT_EQ(restored->status, 201) << restored->body;
  const json back = json::parse(restored->body);
  EXPECT_EQ(back["revision"], base + 2);
  EXPECT_EQ(back["parent"], base + 1);
  const json latest = Json(c.Get(take + "/alignment"));
  EXPECT_EQ(latest["revision"], base + 2);
  EXPECT_EQ(latest["alignment"], first["alignment"]);
  EXPECT_THAT(latest["description"].get<std::string>(), HasSubstr("restored revision"));
  ExpectError(PostJson(c,
                       take + "/alignments/" + std::to_string(base) + "/restore",
                       {{"base", base + 1}, {"author", "ana"}}),
              409,
              "revision " + std::to_string(base + 2));
  ExpectError(PostJson(c, take + "/alignments/99/restore", {{"base", base + 2}, {"author", "ana"}}),
              404,
              "no alignment revision 99");

  // The rebuild after the saves brings the take's nodes up to date.
  ASSERT_TRUE(JobsFinish(c, 180));
  for (const json& j : Json(c.Get("/api/jobs"))) {
    EXPECT_EQ(j["kind"], "rebuild");
    EXPECT_EQ(j["state"], "done") << j.dump();
  }
  EXPECT_EQ(Json(c.Get(take))["nodes_stale"], false);
  EXPECT_EQ(Json(c.Get(take))["alignment_revision"], base + 2);
}

TEST(EditorRoutes, RefusesBadSaves) {
  const std::string db = CopyOfDatabase(pipeline::TestDir());
  CopyTake(db, kTake, "silent_take", {});
  auto server = StartOn(db);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  const std::string take = std::string("/api/takes/") + kTake;
  const json first = Json(c.Get(take + "/alignment"));
  const int64_t base = first["revision"];
  const json good = {{"base", base},
                     {"author", "ana"},
                     {"description", "an edit"},
                     {"alignment", first["alignment"]}};
  auto with = [&](const char* key, const json& value) {
    json body = good;
    if (value.is_discarded()) {
      body.erase(key);
    } else {
      body[key] = value;
    }
    return PostJson(c, take + "/alignment", body);
  };
  const json missing(json::value_t::discarded);
  ExpectError(with("base", missing), 400, "base");
  ExpectError(with("base", "1"), 400, "base");
  ExpectError(with("base", -1), 400, "base");
  ExpectError(with("base", 1.5), 400, "base");
  ExpectError(with("author", missing), 400, "author");
  ExpectError(with("author", ""), 400, "author");
  ExpectError(with("description", "two\nlines"), 400, "description");
  ExpectError(with("author", "a\tb"), 400, "author");
  ExpectError(with("author", std::string(kMaxAuthorBytes + 1, 'a')), 400, "author");
  ExpectError(with("description", std::string(kMaxNoteBytes + 1, 'n')), 400, "description");
  {
    // A word label is one line of a word's length.
    json words = first["alignment"];
    const json& p = words["phones"][1];
    words["words"] =
        json::array({{{"word", "two\nlines"}, {"start", p["start"]}, {"end", p["end"]}}});
    ExpectError(with("alignment", words), 422, "words[0]");
    words["words"][0]["word"] = std::string(kMaxWordBytes + 1, 'w');
    ExpectError(with("alignment", words), 422, "words[0]");
  }
  ExpectError(with("alignment", missing), 400, "alignment");
  ExpectError(with("alignment", json::array()), 400, "alignment");
  ExpectError(with("alignment", {{"words", json::array()}}), 400, "phones");
  ExpectError(c.Post((take + "/alignment").c_str(), good.dump(), "text/plain"), 415, "JSON");
  ExpectError(PostJson(c, "/api/takes/nosuch/alignment", good), 404, "nosuch");

  // An unknown phone: 422 naming it; a boundary moved past its neighbour: 422. Nothing written.
  json unknown = first["alignment"];
  unknown["phones"][1]["phone"] = "qq";
  auto r = with("alignment", unknown);
  ExpectError(r, 422, "problem");
  const json problems = json::parse(r->body)["problems"];
  ASSERT_FALSE(problems.empty());
  EXPECT_THAT(problems[0]["message"].get<std::string>(), HasSubstr("'qq'")) << r->body;
  json past = first["alignment"];
  const size_t k = MovablePhone(past);
  const double after = past["phones"][k + 1]["end"].get<double>() + 0.01;
  past["phones"][k]["end"] = after;
  past["phones"][k + 1]["start"] = after;
  ExpectError(with("alignment", past), 422, "duration must be positive");
  json overlap = first["alignment"];
  overlap["phones"][k]["end"] = overlap["phones"][k + 1]["start"].get<double>() + 0.01;
  ExpectError(with("alignment", overlap), 422, "overlap");
  json arpabet = first["alignment"];
  json late = first["alignment"];
  late["phones"].back()["end"] = late["phones"].back()["end"].get<double>() + 5;
  ExpectError(with("alignment", late), 422, "after the take's end");
  EXPECT_EQ(Json(c.Get(take + "/alignments"))["latest"], base);
  EXPECT_TRUE(Json(c.Get("/api/jobs")).empty());
  ExpectError(
      c.Get(take + "/alignments/" + std::to_string(base + 1)), 404, "no alignment revision");
  ExpectError(c.Get(take + "/alignments/0"), 404, "no alignment revision 0");
  ExpectError(c.Get(take + "/alignments/99999999999999999999"), 404, "no alignment revision");

  // Labels from other sets are mapped; a take without audio is measured by its frames.
  for (json& p : arpabet["phones"]) {
    std::string label = p["phone"];
    std::transform(label.begin(), label.end(), label.begin(), ::toupper);
    p["phone"] = label == "PAU" ? "sil" : label;
  }
  json silent = good;
  silent["base"] = 0;
  silent["alignment"] = arpabet;
  auto mapped = PostJson(c, "/api/takes/silent_take/alignment", silent);
  ASSERT_TRUE(mapped);
  ASSERT_EQ(mapped->status, 201) << mapped->body;
  EXPECT_TRUE(json::parse(mapped->body)["parent"].is_null());
  EXPECT_EQ(json::parse(mapped->body)["alignment"], first["alignment"]);
  silent["base"] = 1;
  silent["alignment"] = late;
  ExpectError(PostJson(c, "/api/takes/silent_take/alignment", silent), 422, "after the take's end");
  ASSERT_TRUE(JobsFinish(c, 180));
}

std::string SharedTextGrid(const char* name) {
  std::ifstream in(testing::SharedDataDir() / "textgrid" / name, std::ios::binary);
  EXPECT_TRUE(in.good()) << name;
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(EditorRoutes, ParsesAndWritesAlignmentFiles) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  auto server = StartOn(RebuiltDatabase());
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  const std::string text = SharedTextGrid("s02_mfa.TextGrid");
  const json parsed =
      Json(PostJson(c, "/api/align/parse", {{"name", "s02_mfa.TextGrid"}, {"text", text}}));
  EXPECT_EQ(parsed["format"], "textgrid");
  EXPECT_TRUE(parsed["problems"].empty()) << parsed.dump();
  const Result<align::ReadResult> local = align::ReadAlignment(text, "s02_mfa.TextGrid");
  ASSERT_TRUE(local.ok()) << local.message();
  ASSERT_FALSE(local->alignment.phones.empty());
  const align::Alignment alignment = AlignmentOf(parsed["alignment"]);
  ExpectSamePhones(alignment, local->alignment, 0);
  EXPECT_EQ(alignment.words.size(), local->alignment.words.size());
  for (const align::Interval& p : alignment.phones) EXPECT_TRUE(align::IsFestivalPhone(p.label));

  // Written in each format and read back: the same phones.
  for (const char* format : {"textgrid", "festival", "htk", "json"}) {
    auto written =
        PostJson(c, "/api/align/write", {{"alignment", parsed["alignment"]}, {"format", format}});
    ASSERT_TRUE(written);
    ASSERT_EQ(written->status, 200) << written->body;
    EXPECT_EQ(written->get_header_value("Content-Type"), "text/plain; charset=utf-8");
    const json again = Json(PostJson(
        c, "/api/align/parse", {{"name", std::string("x.") + format}, {"text", written->body}}));
    EXPECT_EQ(again["format"], format);
    ExpectSamePhones(AlignmentOf(again["alignment"]), alignment, 1e-4);
  }
  ExpectError(PostJson(c, "/api/align/parse", {{"name", "notes.txt"}, {"text", "hello, world"}}),
              400,
              "cannot tell the alignment format");
  ExpectError(PostJson(c, "/api/align/parse", {{"name", "a.TextGrid"}}), 400, "text");
  ExpectError(
      PostJson(c, "/api/align/parse", {{"name", "a.TextGrid"}, {"text", text}, {"tier", "nosuch"}}),
      400,
      "nosuch");
  ExpectError(
      PostJson(c, "/api/align/write", {{"alignment", parsed["alignment"]}, {"format", "praat"}}),
      400,
      "praat");
  json unknown = parsed["alignment"];
  unknown["phones"][1]["phone"] = "qq";
  ExpectError(
      PostJson(c, "/api/align/write", {{"alignment", unknown}, {"format", "htk"}}), 422, "qq");
}

TEST(EditorRoutes, ExportsARevision) {
  auto server = StartOn(RebuiltDatabase());
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  const std::string take = std::string("/api/takes/") + kTake;
  const json latest = Json(c.Get(take + "/alignment"));
  const std::string n = std::to_string(latest["revision"].get<int64_t>());
  const align::Alignment stored = AlignmentOf(latest["alignment"]);
  const std::vector<std::pair<std::string, std::string>> formats = {{"", ".TextGrid"},
                                                                    {"textgrid", ".TextGrid"},
                                                                    {"festival", ".lab"},
                                                                    {"htk", ".lab"},
                                                                    {"json", ".json"}};
  for (const auto& [format, extension] : formats) {
    auto r =
        c.Get(take + "/alignments/" + n + "/export" + (format.empty() ? "" : "?format=" + format));
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "text/plain; charset=utf-8");
    const std::string file = std::string(kTake) + "_r" + n + extension;
    EXPECT_EQ(r->get_header_value("Content-Disposition"), "attachment; filename=\"" + file + "\"");
    const Result<align::ReadResult> read = align::ReadAlignment(r->body, file);
    ASSERT_TRUE(read.ok()) << read.message();
    EXPECT_EQ(read->format, align::ParseAlignFormat(format.empty() ? "textgrid" : format).value());
    EXPECT_TRUE(read->problems.empty()) << align::FormatProblems(file, read->problems);
    ExpectSamePhones(read->alignment, stored, 1e-4);
  }
  ExpectError(c.Get(take + "/alignments/" + n + "/export?format=praat"), 400, "praat");
  ExpectError(c.Get(take + "/alignments/99/export"), 404, "no alignment revision 99");
}

}  // namespace
}  // namespace efase::preview
