// efase db: the motion database — rebuild, stats, export, image, pick, nodes, delete-node,
// draw-node.

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include "app/commands.h"
#include "base/plot.h"
#include "base/text.h"
#include "database/map_image.h"

#include "pipeline/actor_maps.h"
#include "pipeline/motion_model.h"
#include "pipeline/rebuild.h"
#include "pipeline/reports.h"
#include "store/store.h"

namespace efase::app {
namespace {

using nlohmann::json;
using store::Store;

void WriteBytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) throw UsageError{path + ": cannot write the file"};
}

// A progress line on the terminal: rewritten in place on a tty, a line per stage and per tenth
// otherwise.
class ProgressLine {
 public:
  void operator()(const pipeline::RebuildProgress& p) {
    // Off a terminal (a log, CI): one line when a stage is done.
    const bool tty = isatty(2) != 0;
    if (!tty && p.done != p.total) return;
    const int width = 30;
    const int filled = p.total > 0 ? static_cast<int>(width * p.done / p.total) : width;
    std::cerr << (tty ? "\r\033[K" : "") << "efase: db rebuild: " << p.stage << " ["
              << std::string(filled, '#') << std::string(width - filled, '.') << "] " << p.done
              << "/" << p.total << " " << p.item << (tty && p.done < p.total ? "" : "\n")
              << std::flush;
  }
};

int RunRebuild(const std::string& db, pipeline::RebuildOptions options, bool json_out) {
  std::unique_ptr<Store> store = OpenExistingStore(db);
  ProgressLine progress;
  const pipeline::RebuildReport r =
      OrFail(pipeline::Rebuild(*store, options, [&](const auto& p) { progress(p); }));
  for (const std::string& w : r.warnings) std::cerr << "efase: db rebuild: " << w << "\n";
  if (json_out) {
    std::cout << r.ToJson() << "\n";
    return 0;
  }
  char line[512];
  std::snprintf(line,
                sizeof line,
                "%s rebuild in %.2f s: %d takes (%d added, %d removed, %d chopped), %lld frames, "
                "%lld nodes (%lld deleted, %lld drawn); PCA %d dims keeping %.2f %% of the "
                "variance (basis %s); %d maps (%d embedded, %d updated, %d relabelled, %d "
                "unchanged, %d dropped); peak memory %.0f MB",
                r.full ? "full" : "incremental",
                r.seconds,
                r.takes,
                r.takes_added,
                r.takes_removed,
                r.takes_chopped,
                static_cast<long long>(r.frames),
                static_cast<long long>(r.nodes),
                static_cast<long long>(r.nodes_deleted),
                static_cast<long long>(r.nodes_drawn),
                r.pca_dims,
                100 * r.pca_variance,
                r.basis_changed ? "new" : "kept",
                r.maps,
                r.maps_embedded,
                r.maps_updated,
                r.maps_relabelled,
                r.maps_unchanged,
                r.maps_dropped,
                r.peak_rss_mb);
  std::cout << line << "\n";
  return 0;
}

int RunCopy(const std::string& from, const std::string& to, bool json_out) {
  std::unique_ptr<Store> source = OpenExistingStore(from);
  std::unique_ptr<Store> destination = OrFail(Store::Open(to));
  const bool tty = isatty(2) != 0;
  const store::CopyReport r =
      OrFail(source->CopyTo(*destination, [&](const std::string& table, int64_t rows) {
        if (tty) std::cerr << "\r\033[Kefase: db copy: " << table << " " << rows << std::flush;
      }));
  if (tty) std::cerr << "\r\033[K";
  if (json_out) {
    json tables = json::array();
    for (const auto& t : r.tables) {
      char digest[17];
      std::snprintf(digest, sizeof digest, "%016llx", static_cast<unsigned long long>(t.digest));
      tables.push_back({{"table", t.name}, {"rows", t.rows}, {"digest", digest}});
    }
    std::cout << json({{"from", source->path()},
                       {"to", destination->path()},
                       {"rows", r.rows},
                       {"seconds", r.seconds},
                       {"verified", true},
                       {"tables", tables}})
                     .dump()
              << "\n";
    return 0;
  }
  for (const auto& t : r.tables) {
    if (t.rows > 0)
      std::printf("  %-20s %8lld rows\n", t.name.c_str(), static_cast<long long>(t.rows));
  }
  std::printf(
      "copied %lld rows of %zu tables from %s to %s in %.2f s; every table read back "
      "with the same rows and digest\n",
      static_cast<long long>(r.rows),
      r.tables.size(),
      source->path().c_str(),
      destination->path().c_str(),
      r.seconds);
  return 0;
}

int RunStats(const std::string& db) {
  std::unique_ptr<Store> store = OpenExistingStore(db);
  std::cout << OrFail(pipeline::StatsJson(*store)).dump() << "\n";
  return 0;
}

int RunExport(const std::string& db, const std::string& phone, const std::string& dir) {
  std::unique_ptr<Store> store = OpenExistingStore(db);
  const auto rows = OrFail(pipeline::ExportCluster(*store, phone));
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw UsageError{dir + ": cannot create the folder: " + ec.message()};
  std::ofstream frames(dir + "/frames.csv"), isomap(dir + "/isomap.csv");
  frames.imbue(std::locale::classic());
  isomap.imbue(std::locale::classic());
  const size_t dims = rows.empty() ? 0 : rows[0].coefficients.size();
  frames << "node,emotion,rel_time";
  for (size_t k = 0; k < dims; ++k) frames << ",c" << k;
  frames << "\n";
  isomap << "node,x,y\n";
  frames.precision(9);
  isomap.precision(12);
  for (const auto& r : rows) {
    frames << r.node << "," << r.emotion << "," << r.rel_time;
    for (float c : r.coefficients) frames << "," << c;
    frames << "\n";
    isomap << r.node << "," << r.x << "," << r.y << "\n";
  }
  frames.close();
  isomap.close();
  if (!frames || !isomap) throw UsageError{dir + ": cannot write the files"};
  std::cout << "wrote " << rows.size() << " frames of /" << phone << "/ (" << dims
            << " coefficients each) to " << dir << "/frames.csv and " << dir << "/isomap.csv\n";
  return 0;
}

std::vector<int64_t> ParseIds(const std::string& list, const std::string& flag) {
  std::vector<int64_t> ids;
  for (std::string_view field : SplitFields(list, ',')) {
    const std::optional<long long> id = ParseInt(Trim(field));
    if (!id) throw UsageError{flag + ": \"" + std::string(field) + "\" is not a node id"};
    ids.push_back(*id);
  }
  return ids;
}

int RunImage(const std::string& db,
             const std::string& phone,
             const std::string& actor,
             const std::string& out,
             const std::string& highlight,
             int size,
             bool no_trajectories) {
  std::unique_ptr<Store> store = OpenExistingStore(db);
  // The stored map, or one actor's own made now.
  auto map = actor.empty() ? OrFail(store->LoadMap(phone, true))
                           : std::optional(OrFail(pipeline::ActorMap(*store, phone, actor)));
  if (!map) throw UsageError{"/" + phone + "/ has no phoneme-Isomap (efase db rebuild first)"};
  if (highlight.empty() && size == 0 && !no_trajectories) {
    WriteBytes(out, map->png);
  } else {
    const auto nodes = OrFail(store->ListNodes(phone));
    std::map<int64_t, int> emotion;
    for (const auto& n : nodes) emotion[n.id] = database::EmotionIndex(n.emotion);
    database::MapPoints points;
    points.coordinates = map->coordinates;
    points.node = map->nodes;
    for (int64_t node : map->nodes)
      points.emotion.push_back(emotion.count(node) ? emotion[node] : -1);
    database::MapImageOptions options;
    options.trajectories = !no_trajectories;
    for (int64_t id : ParseIds(highlight, "--nodes"))
      options.highlight.push_back(static_cast<int>(id));
    const database::MapView view =
        size > 0 ? database::FitView(map->coordinates, size, size) : map->view;
    WriteBytes(out, OrFail(database::RenderMapPng(points, view, options)));
  }
  std::cout << "wrote the map of /" << phone << "/" << (actor.empty() ? "" : " of " + actor) << " ("
            << map->points() << " frames) to " << out << "\n";
  return 0;
}

int RunPick(const std::string& db, const std::string& phone, double x, double y, bool pixel) {
  std::unique_ptr<Store> store = OpenExistingStore(db);
  auto picker = OrFail(pipeline::MapPicker::Load(*store, phone));
  if (pixel) {
    const database::MapView& v = picker->map().view;
    const double mx = v.MapX(x), my = v.MapY(y);
    x = mx;
    y = my;
  }
  const pipeline::PickedFrame f = OrFail(picker->Pick(x, y));
  json vertices = json::array();
  for (int k = 0; k < 3; ++k) {
    if (f.pick.weights[k] == 0 && (f.pick.triangle < 0 && k > 0)) break;
    vertices.push_back(
        {{"node", f.nodes[k]}, {"frame", f.frames[k]}, {"weight", f.pick.weights[k]}});
  }
  json markers = json::array();
  for (size_t m = 0; m + 2 < f.markers.size(); m += 3) {
    markers.push_back({f.markers[m], f.markers[m + 1], f.markers[m + 2]});
  }
  const auto layout = OrFail(store->Layout());
  json out = {{"phoneme", phone},
              {"x", f.pick.x},
              {"y", f.pick.y},
              {"snapped", f.pick.snapped},
              {"distance", f.pick.distance},
              {"triangle", f.pick.triangle},
              {"vertices", vertices},
              {"coefficients", f.coefficients},
              {"marker_names", layout ? layout->names : std::vector<std::string>()},
              {"markers", markers}};
  if (f.pick.snapped) {
    std::cerr << "efase: db pick: the point lies outside the triangulation; it snapped to the "
                 "nearest triangle, "
              << f.pick.distance << " map units away\n";
  }
  std::cout << out.dump() << "\n";
  return 0;
}

int RunNodes(const std::string& db, const std::string& phone) {
  std::unique_ptr<Store> store = OpenExistingStore(db);
  std::cout << OrFail(pipeline::NodesJson(*store, phone)).dump() << "\n";
  return 0;
}

pipeline::RebuildReport Catchup(Store& store) { return OrFail(pipeline::Rebuild(store, {})); }

int RunDeleteNode(const std::string& db,
                  int64_t node,
                  bool restore,
                  const std::string& author,
                  const std::string& note) {
  std::unique_ptr<Store> store = OpenExistingStore(db);
  const auto edit = OrFail(store->SetNodeDeleted(node, !restore, author, note));
  const auto r = Catchup(*store);
  std::cout << (restore ? "restored" : "deleted") << " motion node " << node << " (/" << edit.phone
            << "/" << (edit.take.empty() ? "" : ", take " + edit.take) << ", " << edit.frames
            << " frames); the maps are up to date ("
            << r.maps_updated + r.maps_embedded + r.maps_relabelled << " updated in " << r.seconds
            << " s)\n";
  return 0;
}

int RunDrawNode(const std::string& db, pipeline::DrawnNodeSpec spec, const std::string& points) {
  std::unique_ptr<Store> store = OpenExistingStore(db);
  for (std::string_view pair : SplitFields(points, ';')) {
    const auto xy = SplitFields(Trim(pair), ',');
    const auto x = xy.size() == 2 ? ParseDouble(Trim(xy[0])) : std::nullopt;
    const auto y = xy.size() == 2 ? ParseDouble(Trim(xy[1])) : std::nullopt;
    if (!x || !y) throw UsageError{"--points: \"" + std::string(pair) + "\" is not X,Y"};
    spec.trajectory.push_back({*x, *y});
  }
  const int64_t id = OrFail(pipeline::DrawNode(*store, spec));
  Catchup(*store);
  std::cout << "drew motion node " << id << " (/" << spec.phone << "/, " << spec.emotion << ", "
            << spec.duration_s << " s)\n";
  return 0;
}

}  // namespace

void WarnIfPlotsHaveNoText(const std::string& command) {
  if (const Status font = CheckPlotFont(); !font.ok())
    std::cerr << "efase: " << command << ": warning: " << font.message() << "\n";
}

std::unique_ptr<Store> OpenExistingStore(const std::string& path) {
  if (path.empty()) throw UsageError{"--db: give the database file"};
  if (!Store::IsServer(path) && !std::filesystem::exists(path)) {
    throw UsageError{path + ": no such database"};
  }
  return OrFail(Store::Open(path));
}

namespace {

// `efase db --help`.
constexpr const char* kDbUsage =
    "usage: efase db rebuild --db DB [--full] [--json] [--variance V | --dims N]\n"
    "                        [--exact-limit N] [--wait]\n"
    "  builds the motion model: motion nodes from the takes' alignments, the PCA of all\n"
    "  clean frames (the fewest dimensions keeping V of the variance, default 0.985, or N),\n"
    "  a phoneme-Isomap per phone with its triangulation and picture. Incremental: only what\n"
    "  changed since the last rebuild is recomputed; --full recomputes everything.\n"
    "  Clusters of more than N frames (default 10000) get a landmark Isomap. One rebuild of a\n"
    "  database runs at a time: another one running is an error naming it (--wait: after it).\n"
    "usage: efase db stats --db DB --json\n"
    "  takes, frames, nodes, phonemes, PCA dims and variance, per-phoneme cluster sizes and\n"
    "  maps, emotion separation (k-NN accuracy) in 2-D Isomap versus 2-D PCA, the last\n"
    "  rebuild's report with its timings\n"
    "usage: efase db export --db DB --phoneme P --out DIR\n"
    "  DIR/frames.csv: node, emotion, rel_time, c0..cK-1; DIR/isomap.csv: node, x, y (the\n"
    "  same rows: the map's points)\n"
    "usage: efase db image --db DB --phoneme P --out FILE.png [--nodes ID,...] [--size PX]\n"
    "                      [--no-trajectories] [--actor A]\n"
    "  --actor: that actor's own map of the phone, made now (a database of several actors)\n"
    "usage: efase db pick --db DB --phoneme P --x X --y Y [--pixel] --json\n"
    "  the frame at map point (X, Y) (--pixel: picture column and row): the covering\n"
    "  triangle, its vertices (node, frame, weight), the interpolated PCA coefficients and\n"
    "  markers (mm, head frame); a point outside the triangulation snaps to the nearest\n"
    "  triangle and says so\n"
    "usage: efase db nodes --db DB [--phoneme P] --json\n"
    "  id, take, phoneme, prev, next (node ids), prev_phoneme, next_phoneme, emotion,\n"
    "  first_frame, frames, start, end, deleted, ...\n"
    "usage: efase db delete-node --db DB --node ID [--restore] [--author NAME] [--note TEXT]\n"
    "  deletes a contaminated node (out of synthesis and the maps) or restores it\n"
    "usage: efase db copy --from SRC --to DST [--json]\n"
    "  every table of SRC into DST (SQLite file or postgresql:// URL either way; DST must have\n"
    "  no takes), in one transaction checked before it commits: each table's rows and a\n"
    "  digest of them read back the same\n"
    "usage: efase db draw-node --db DB --phoneme P --points \"X,Y;X,Y;...\" --emotion E\n"
    "                          [--duration S] [--prev P] [--next P] [--author NAME]\n"
    "  a new node from a trajectory drawn on the map, S seconds long (default 0.1)\n";

// Each subcommand's options and what it runs.
SubcommandAction AddRebuild(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  auto options = std::make_shared<pipeline::RebuildOptions>();
  auto dims = std::make_shared<int>(0);
  CLI::App* rebuild = cmd.add_subcommand("rebuild", "build the motion model");
  rebuild->add_option("--db", *db)->required();
  rebuild->add_flag("--full", options->full);
  rebuild->add_flag("--wait", options->wait_for_other);
  rebuild->add_flag("--json", *json_out);
  rebuild->add_option("--variance", options->pca.variance);
  rebuild->add_option("--dims", *dims);
  rebuild->add_option("--exact-limit", options->isomap.exact_limit);
  return {rebuild, [=] {
            pipeline::RebuildOptions o = *options;
            o.pca.fixed_dims = *dims;
            return RunRebuild(*db, o, *json_out);
          }};
}

SubcommandAction AddStats(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  CLI::App* stats = cmd.add_subcommand("stats", "the model's figures");
  stats->add_option("--db", *db)->required();
  stats->add_flag("--json", *json_out);
  return {stats, [=] { return RunStats(*db); }};
}

SubcommandAction AddExport(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto phone = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  CLI::App* exp = cmd.add_subcommand("export", "a cluster's frames and map as CSV");
  exp->add_option("--db", *db)->required();
  exp->add_option("--phoneme", *phone)->required();
  exp->add_option("--out", *out)->required();
  return {exp, [=] { return RunExport(*db, *phone, *out); }};
}

SubcommandAction AddImage(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto phone = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto highlight = std::make_shared<std::string>();
  auto size = std::make_shared<int>(0);
  auto no_trajectories = std::make_shared<bool>(false);
  auto actor = std::make_shared<std::string>();
  CLI::App* image = cmd.add_subcommand("image", "a map's picture");
  image->add_option("--db", *db)->required();
  image->add_option("--phoneme", *phone)->required();
  image->add_option("--out", *out)->required();
  image->add_option("--nodes", *highlight);
  image->add_option("--size", *size)->check(CLI::Range(64, 4096));
  image->add_flag("--no-trajectories", *no_trajectories);
  image->add_option("--actor", *actor, "that actor's own map, made now");
  return {image,
          [=] { return RunImage(*db, *phone, *actor, *out, *highlight, *size, *no_trajectories); }};
}

SubcommandAction AddPick(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto phone = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  auto x = std::make_shared<double>(0);
  auto y = std::make_shared<double>(0);
  auto pixel = std::make_shared<bool>(false);
  CLI::App* pick = cmd.add_subcommand("pick", "the frame at a point of a map");
  pick->add_option("--db", *db)->required();
  pick->add_option("--phoneme", *phone)->required();
  pick->add_option("--x", *x)->required();
  pick->add_option("--y", *y)->required();
  pick->add_flag("--pixel", *pixel);
  pick->add_flag("--json", *json_out);
  return {pick, [=] { return RunPick(*db, *phone, *x, *y, *pixel); }};
}

SubcommandAction AddNodes(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto phone = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  CLI::App* nodes = cmd.add_subcommand("nodes", "list motion nodes");
  nodes->add_option("--db", *db)->required();
  nodes->add_option("--phoneme", *phone);
  nodes->add_flag("--json", *json_out);
  return {nodes, [=] { return RunNodes(*db, *phone); }};
}

SubcommandAction AddCopy(CLI::App& cmd) {
  auto from = std::make_shared<std::string>();
  auto to = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  CLI::App* copy = cmd.add_subcommand("copy", "copy a whole database to another engine");
  copy->add_option("--from", *from)->required();
  copy->add_option("--to", *to)->required();
  copy->add_flag("--json", *json_out);
  return {copy, [=] { return RunCopy(*from, *to, *json_out); }};
}

std::shared_ptr<std::string> DefaultAuthor() {
  return std::make_shared<std::string>(std::getenv("USER") ? std::getenv("USER") : "efase");
}

SubcommandAction AddDeleteNode(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto node = std::make_shared<int64_t>(0);
  auto restore = std::make_shared<bool>(false);
  auto author = DefaultAuthor();
  auto note = std::make_shared<std::string>();
  CLI::App* del = cmd.add_subcommand("delete-node", "delete or restore a node");
  del->add_option("--db", *db)->required();
  del->add_option("--node", *node)->required();
  del->add_flag("--restore", *restore);
  del->add_option("--author", *author);
  del->add_option("--note", *note);
  return {del, [=] { return RunDeleteNode(*db, *node, *restore, *author, *note); }};
}

SubcommandAction AddDrawNode(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto spec = std::make_shared<pipeline::DrawnNodeSpec>();
  auto points = std::make_shared<std::string>();
  auto author = DefaultAuthor();
  auto note = std::make_shared<std::string>();
  CLI::App* draw = cmd.add_subcommand("draw-node", "a node from a drawn trajectory");
  draw->add_option("--db", *db)->required();
  draw->add_option("--phoneme", spec->phone)->required();
  draw->add_option("--points", *points)->required();
  draw->add_option("--emotion", spec->emotion)->required();
  draw->add_option("--duration", spec->duration_s);
  draw->add_option("--prev", spec->prev_phone);
  draw->add_option("--next", spec->next_phone);
  draw->add_option("--author", *author);
  draw->add_option("--note", *note);
  return {draw, [=] {
            pipeline::DrawnNodeSpec s = *spec;
            s.author = *author;
            s.note = *note;
            return RunDrawNode(*db, s, *points);
          }};
}

}  // namespace

CommandSpec DbCommand() {
  return {"db",
          "the motion database: rebuild, stats, export, image, pick, nodes, node edits",
          kDbUsage,
          [](CLI::App& cmd) -> std::function<int()> {
            cmd.require_subcommand(1);
            return RunGiven({AddRebuild(cmd),
                             AddStats(cmd),
                             AddExport(cmd),
                             AddImage(cmd),
                             AddPick(cmd),
                             AddNodes(cmd),
                             AddCopy(cmd),
                             AddDeleteNode(cmd),
                             AddDrawNode(cmd)});
          }};
}

}  // namespace efase::app
