#pragma once

// Face models in the stage server: what the 3D view of every page needs to show the deformed
// mesh instead of the marker surface, and exports of takes and synthesis results on a model.
//
//   GET /api/face/models                  [{name, source, vertices, blendshapes, fit_rms_mm,
//                                         created, version}]
//   GET /api/face/models/NAME/mesh.glb    the model's mesh as binary glTF (metres; its
//                                         blendshapes as morph targets)
//   GET /api/face/models/NAME/rig         {name, version, vertices, markers (names), neutral
//                                         (markers × 3, mm, head frame), transform {scale,
//                                         rotation, translation}: head frame -> mesh, mesh_url,
//                                         weights_url}
//   GET /api/face/models/NAME/weights     float32 vertices × markers, row-major: vertex v moves
//                                         by sum_p w[v][p] · s R (x_p - neutral_p)
//   (?version=V on the mesh and the weights: 409 when the model is no longer that version)
//   GET /api/takes/ID/face?model=NAME&format=glb|livelink[&rate=HZ]
//   GET /api/synth/N/face?model=NAME&format=glb|livelink[&rate=HZ]
//                                         a clean take or a kept synthesis result on the model:
//                                         the deformed mesh as glTF, or ARKit blendshape curves as
//                                         a Live Link Face CSV (attachments)
//
// Rigs (the solved deformation) are kept per model until the model changes.

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "pipeline/face_models.h"

namespace efase::preview::http {
class Router;
}  // namespace efase::preview::http

namespace efase::preview {

class SynthSession;

class FaceRigCache {
 public:
  struct Entry {
    std::string name;
    std::string version;  // the model's (FaceModelRecord::version)
    std::unique_ptr<pipeline::FaceRig> rig;
    std::mutex deforming;  // FaceRig::Deform is one caller at a time
  };
  // The rig of model `name` as stored now, built once per version; null when there is no such
  // model. Errors: as pipeline::FaceRig::Load.
  Result<std::shared_ptr<Entry>> Get(store::Store& store, const std::string& name);

 private:
  std::mutex mu_;        // guards entries_
  std::mutex building_;  // held while a rig is built
  std::vector<std::shared_ptr<Entry>> entries_;
};

struct FaceContext {
  std::string db;
  FaceRigCache* rigs = nullptr;
  SynthSession* synthesis = nullptr;
};

void AddFaceRoutes(http::Router& http, const FaceContext& context);

}  // namespace efase::preview
