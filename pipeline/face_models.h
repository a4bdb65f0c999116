#pragma once

// The database's face models: made from a mesh file (OBJ, glTF) and the database's neutral
// face, kept in the store, and loaded as a rig that turns frames of the database layout into
// the deformed mesh, for the preview and for export (glTF animation, Live Link Face CSV).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/head_pose.h"

#include "face/blendshapes.h"
#include "face/correspondence.h"
#include "face/deformation.h"
#include "face/mesh.h"
#include "store/store.h"

namespace efase::pipeline {

// The face at rest in the database: each marker's median over the first 50 ms of every clean
// take tagged neutral (of every clean take when none is), where a capture starts silent and
// still. Errors: no clean take, a marker never seen there.
struct NeutralFace {
  devices::MarkerLayout layout;
  std::vector<float> positions;  // layout markers × 3, mm, head frame
  int takes = 0;                 // the takes it was taken from
};
Result<NeutralFace> EstimateNeutralFace(store::Store& store);

// A mesh file by its extension: .obj, .glb or .gltf (with the blendshapes its morph targets
// hold; OBJ has none).
struct MeshFile {
  face::Mesh mesh;
  face::BlendshapeSet blendshapes;
};
Result<MeshFile> ReadMeshFile(const std::string& path);

struct FaceModelSource {
  std::string name;
  std::string mesh_path;
  // Given: the correspondence is read from it and used as it is. Else it is fitted: the neutral
  // layout placed by `guide` (a correspondence for the same mesh, such as the one the simulator
  // writes; markers not in the database are ignored) or where its coordinates put it, then
  // iterated closest points.
  std::string correspondence_path;
  std::string guide_path;
  bool rigid = false;  // fit a rigid motion instead of a similarity
};

struct MadeFaceModel {
  store::FaceModelRecord record;
  bool fitted = false;
  face::FitReport fit;
};

// Makes the model from its files and the database's neutral face (not yet stored). Errors: the
// files (a mesh without faces, a correspondence naming unknown markers or points off the mesh),
// the neutral face.
Result<MadeFaceModel> MakeFaceModel(store::Store& store, const FaceModelSource& source);

// A stored model ready to deform frames of the database layout.
class FaceRig {
 public:
  // Errors: a record that does not read back (mesh, correspondence), markers the layout lacks.
  static Result<std::unique_ptr<FaceRig>> Create(const store::FaceModelRecord& record,
                                                 const devices::MarkerLayout& layout);
  // Loads model `name` of the store. Errors: no such model, no layout yet, as Create.
  static Result<std::unique_ptr<FaceRig>> Load(store::Store& store, const std::string& name);

  // The mesh (mesh frame, mm) when the markers are at `frame` (layout markers × 3, mm, head
  // frame; NaN for a missing marker: not displaced) into `vertices` (V × 3).
  void Deform(const float* frame, float* vertices) const;

  const std::string& name() const { return name_; }
  const face::Mesh& mesh() const { return mesh_; }
  const face::BlendshapeSet& blendshapes() const { return blendshapes_; }
  const face::Correspondence& correspondence() const { return correspondence_; }
  const face::FeatureDeformer& deformer() const { return *deformer_; }
  // For each correspondence marker, its index in the layout.
  const std::vector<int>& layout_index() const { return layout_index_; }
  // The neutral marker positions (correspondence markers × 3, mm, head frame).
  const std::vector<float>& neutral() const { return neutral_; }
  // Markers in a frame: the layout's.
  int layout_markers() const { return layout_markers_; }
  const std::string& version() const { return version_; }

 private:
  std::string name_;
  std::string version_;
  int layout_markers_ = 0;
  face::Mesh mesh_;
  face::BlendshapeSet blendshapes_;
  face::Correspondence correspondence_;
  std::unique_ptr<face::FeatureDeformer> deformer_;
  std::vector<int> layout_index_;
  std::vector<float> neutral_;
  std::vector<float> points_;  // the markers' neutral points on the mesh
  mutable std::vector<float> positions_;
};

// An animation of the layout's markers: frames × layout markers × 3, mm, head frame.
struct MarkerAnimation {
  std::string name;
  double rate_hz = 120;
  int64_t frames = 0;
  std::vector<float> xyz;
  std::vector<ingest::HeadPose> poses;  // world_from_head per frame, or empty (no head motion)
};

// A stored take's clean frames and head poses. Errors: no such take, a take not cleaned.
Result<MarkerAnimation> TakeAnimation(store::Store& store, const std::string& id);
// A motion file (C3D, TRC; a synthesis result, say) in the database layout: its markers matched
// by name (those it lacks are missing), millimetres. Errors: the file, no marker in common.
Result<MarkerAnimation> MotionFileAnimation(const std::string& path,
                                            const devices::MarkerLayout& layout);

// The deformed mesh as binary glTF (face/gltf.h), resampled to `rate_hz` (0: the animation's
// own rate; each output frame is the input frame at or before its time); the frame count into
// `frames` when given. Errors: frames not of the rig's layout, more frames or coordinates than
// one file holds (face::CheckGltfAnimationSize), checked before anything is made.
Result<std::vector<uint8_t>> ExportGlb(const FaceRig& rig,
                                       const MarkerAnimation& animation,
                                       double rate_hz,
                                       int64_t* frames = nullptr);

// ARKit blendshape curves fitted per frame against the model's blendshapes (face/blendshapes.h),
// as a Live Link Face CSV at the animation's rate; head rotations from the poses. Errors: a
// model without ARKit-named blendshapes.
Result<std::string> ExportLiveLink(const FaceRig& rig, const MarkerAnimation& animation);

}  // namespace efase::pipeline
