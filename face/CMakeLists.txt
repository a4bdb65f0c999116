find_package(Eigen3 3.3 REQUIRED NO_MODULE)
efase_add_library(face
  SOURCES
    mesh.cc
    deformation.cc
    correspondence.cc
    gltf.cc
    gltf_reader.cc
    blendshapes.cc
  PUBLIC_DEPS efase::base
  PRIVATE_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json
)
