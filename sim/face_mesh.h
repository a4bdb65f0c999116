#pragma once

// The simulated face as a face model (face/): a mesh of the surface its markers lie on, ARKit
// blendshapes made by the simulator's own motion of that surface, and each marker's point on
// the mesh. `efase sim session` writes them beside the takes, so a database made from a
// simulated session has a face out of the box.

#include <string>

#include "base/status.h"
#include "sim/face.h"

#include "face/blendshapes.h"
#include "face/correspondence.h"
#include "face/mesh.h"

namespace efase::sim {

// The front of the head (FaceSurfaceZ) over the face, a grid of 2.5 mm, head frame (mm).
face::Mesh DefaultFaceMesh();

// Blendshapes of `mesh` (vertices on the face's surface) with ARKit names, each the surface's
// motion at one control's full value (left and right halves apart where ARKit has both): jaw
// open, lips closed over the open jaw, pucker, smile, frown, stretch, upper lip up, lower lip
// down, press, lower lip rolled in, cheek squint, brows down, inner brows up, blinks.
face::BlendshapeSet DefaultFaceBlendshapes(const face::Mesh& mesh);

// Every marker of DefaultFace() at its nearest point of `mesh`, in the head frame (the
// transform is the identity). A guide for fitting a database's neutral layout to the mesh.
face::Correspondence DefaultFaceCorrespondence(const face::Mesh& mesh);

// Writes face.obj (the mesh), face.glb (the mesh with its blendshapes as named morph targets)
// and face.correspondence.json into `dir`. Errors: file writes.
Status WriteDefaultFaceModel(const std::string& dir);

}  // namespace efase::sim
