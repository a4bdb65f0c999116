// efase face: the database's face models — add (with the correspondence fitted or given),
// list, remove, and export a take or a motion file as the deformed mesh (glTF) or as ARKit
// blendshape curves (Live Link Face CSV).

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <nlohmann/json.hpp>

#include "app/commands.h"
#include "base/text.h"

#include "pipeline/face_models.h"
#include "store/store.h"

namespace efase::app {
namespace {

using nlohmann::json;
using store::Store;

int RunAdd(const std::string& db, const pipeline::FaceModelSource& source, bool json_out) {
  if (!source.correspondence_path.empty() && !source.guide_path.empty()) {
    throw UsageError{
        "face add: give --correspondence (used as it is) or --guide (for the fit), "
        "not both"};
  }
  std::unique_ptr<Store> store = OpenExistingStore(db);
  const pipeline::MadeFaceModel made = OrFail(pipeline::MakeFaceModel(*store, source));
  OrFail(store->PutFaceModel(made.record));
  const store::FaceModelRecord& r = made.record;
  if (json_out) {
    json out = {{"name", r.name},
                {"source", r.source},
                {"vertices", r.vertices},
                {"blendshapes", r.blendshapes},
                {"markers", r.neutral.size() / 3},
                {"fitted", made.fitted}};
    if (made.fitted) {
      out["fit"] = {{"rms_mm", made.fit.rms_mm},
                    {"max_mm", made.fit.max_mm},
                    {"worst", made.fit.worst},
                    {"iterations", made.fit.iterations}};
    }
    std::cout << out.dump() << "\n";
    return 0;
  }
  std::printf("face model %s: %s, %d vertices, %d blendshapes, %zu markers\n",
              r.name.c_str(),
              r.source.c_str(),
              r.vertices,
              r.blendshapes,
              r.neutral.size() / 3);
  if (made.fitted) {
    std::printf(
        "fitted in %d iterations: markers %.3f mm RMS from the surface, at most %.3f mm "
        "(%s)\n",
        made.fit.iterations,
        made.fit.rms_mm,
        made.fit.max_mm,
        made.fit.worst.c_str());
  }
  return 0;
}

int RunList(const std::string& db, bool json_out) {
  std::unique_ptr<Store> store = OpenExistingStore(db);
  const std::vector<store::FaceModelRecord> models = OrFail(store->ListFaceModels());
  if (json_out) {
    json out = json::array();
    for (const auto& m : models) {
      out.push_back({{"name", m.name},
                     {"source", m.source},
                     {"vertices", m.vertices},
                     {"blendshapes", m.blendshapes},
                     {"fit_rms_mm", m.fit_rms_mm ? json(*m.fit_rms_mm) : json(nullptr)},
                     {"created", m.created}});
    }
    std::cout << out.dump() << "\n";
    return 0;
  }
  if (models.empty()) std::printf("no face models (efase face add makes one)\n");
  for (const auto& m : models) {
    std::printf("%-16s %-24s %6d vertices %3d blendshapes  %s\n",
                m.name.c_str(),
                m.source.c_str(),
                m.vertices,
                m.blendshapes,
                m.created.c_str());
  }
  return 0;
}

struct ExportArgs {
  std::string db, model, take, motion, out;
  double rate = 0;
  bool json_out = false;
};

int RunExport(const ExportArgs& a) {
  if (a.take.empty() == a.motion.empty()) {
    throw UsageError{"face export: give --take ID or --motion FILE (one of them)"};
  }
  const std::string ext = Lower(std::filesystem::path(a.out).extension().string());
  if (ext != ".glb" && ext != ".csv") {
    throw UsageError{
        "face export: --out FILE.glb (the deformed mesh, glTF) or FILE.csv (Live "
        "Link Face blendshape curves)"};
  }
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<Store> store = OpenExistingStore(a.db);
  std::unique_ptr<pipeline::FaceRig> rig = OrFail(pipeline::FaceRig::Load(*store, a.model));
  pipeline::MarkerAnimation animation;
  if (!a.take.empty()) {
    animation = OrFail(pipeline::TakeAnimation(*store, a.take));
  } else {
    const std::optional<devices::MarkerLayout> layout = OrFail(store->Layout());
    animation = OrFail(pipeline::MotionFileAnimation(a.motion, *layout));
  }
  std::string bytes;
  int64_t frames = animation.frames;
  double rate = animation.rate_hz;
  if (ext == ".glb") {
    const std::vector<uint8_t> glb = OrFail(pipeline::ExportGlb(*rig, animation, a.rate, &frames));
    bytes.assign(glb.begin(), glb.end());
    if (a.rate > 0) rate = a.rate;
  } else {
    if (a.rate > 0) throw UsageError{"face export: --rate is for glTF; the CSV keeps every frame"};
    bytes = OrFail(pipeline::ExportLiveLink(*rig, animation));
  }
  std::ofstream out(a.out, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) throw UsageError{a.out + ": cannot write the file"};
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (a.json_out) {
    std::cout << json({{"out", a.out},
                       {"format", ext == ".glb" ? "gltf" : "livelink"},
                       {"model", rig->name()},
                       {"frames", frames},
                       {"rate", rate},
                       {"vertices", rig->mesh().vertex_count()},
                       {"bytes", bytes.size()},
                       {"seconds", seconds}})
                     .dump()
              << "\n";
  } else {
    std::printf(
        "%s: %lld frames at %g Hz of %s on face model %s (%d vertices), %zu bytes in "
        "%.2f s\n",
        a.out.c_str(),
        static_cast<long long>(frames),
        rate,
        animation.name.c_str(),
        rig->name().c_str(),
        rig->mesh().vertex_count(),
        bytes.size(),
        seconds);
  }
  return 0;
}

}  // namespace

CommandSpec FaceCommand() {
  return {
      "face",
      "face models: add a mesh with its marker correspondence, list, remove, export animation",
      "usage: efase face add --db DB --name NAME --mesh FILE [--correspondence FILE |\n"
      "                      --guide FILE] [--rigid] [--json]\n"
      "  a face model from a mesh (.obj, .glb, .gltf; a glTF's morph targets are its\n"
      "  blendshapes): with --correspondence, the markers' points on the mesh as given; else\n"
      "  the database's neutral face (the first 50 ms of its neutral takes) is fitted to the\n"
      "  mesh (a similarity, --rigid: a rigid motion; placed first by the markers --guide\n"
      "  names, such as the face.correspondence.json efase sim session writes) and each marker\n"
      "  projected to its nearest surface point; the fit's residual is reported\n"
      "usage: efase face list --db DB [--json]\n"
      "usage: efase face remove --db DB --name NAME\n"
      "usage: efase face export --db DB --model NAME (--take ID | --motion FILE) --out FILE\n"
      "                         [--rate HZ] [--json]\n"
      "  a clean take or a motion file in the database layout (a synthesis result's C3D/TRC)\n"
      "  on the model: FILE.glb, the deformed mesh as glTF 2.0 (a morph target a frame, at\n"
      "  HZ, default the motion's rate); FILE.csv, ARKit blendshape curves fitted to the\n"
      "  model's blendshapes as a Live Link Face CSV\n",
      [](CLI::App& cmd) -> std::function<int()> {
        cmd.require_subcommand(1);
        auto db = std::make_shared<std::string>();
        auto json_out = std::make_shared<bool>(false);
        auto source = std::make_shared<pipeline::FaceModelSource>();
        CLI::App* add = cmd.add_subcommand("add", "add or replace a face model");
        add->add_option("--db", *db)->required();
        add->add_option("--name", source->name)->required();
        add->add_option("--mesh", source->mesh_path)->required();
        add->add_option("--correspondence", source->correspondence_path);
        add->add_option("--guide", source->guide_path);
        add->add_flag("--rigid", source->rigid);
        add->add_flag("--json", *json_out);
        CLI::App* list = cmd.add_subcommand("list", "the database's face models");
        list->add_option("--db", *db)->required();
        list->add_flag("--json", *json_out);
        auto name = std::make_shared<std::string>();
        CLI::App* remove = cmd.add_subcommand("remove", "remove a face model");
        remove->add_option("--db", *db)->required();
        remove->add_option("--name", *name)->required();
        auto e = std::make_shared<ExportArgs>();
        CLI::App* exp = cmd.add_subcommand("export", "a take or motion file on a face model");
        exp->add_option("--db", e->db)->required();
        exp->add_option("--model", e->model)->required();
        exp->add_option("--take", e->take);
        exp->add_option("--motion", e->motion);
        exp->add_option("--out", e->out)->required();
        exp->add_option("--rate", e->rate)->check(CLI::Range(0.0, 1000.0));
        exp->add_flag("--json", e->json_out);
        return [=]() -> int {
          if (add->parsed()) return RunAdd(*db, *source, *json_out);
          if (list->parsed()) return RunList(*db, *json_out);
          if (remove->parsed()) {
            std::unique_ptr<Store> store = OpenExistingStore(*db);
            OrFail(store->DeleteFaceModel(*name));
            std::printf("removed face model %s\n", name->c_str());
            return 0;
          }
          if (exp->parsed()) return RunExport(*e);
          return 2;
        };
      }};
}

}  // namespace efase::app
