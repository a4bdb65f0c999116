find_package(Eigen3 3.3 REQUIRED NO_MODULE)
efase_add_library(sim
  SOURCES
    articulation.cc
    face.cc
    face_mesh.cc
    festival.cc
    phones.cc
    plot.cc
    sentences.cc
    session.cc
    actors.cc
    nonspeech.cc
    stage.cc
    fault_spec.cc
    stream_server.cc
    natnet_server.cc
  PUBLIC_DEPS efase::devices efase::face
  PRIVATE_DEPS efase::align Eigen3::Eigen nlohmann_json::nlohmann_json
)
