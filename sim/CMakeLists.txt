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
# The tests' simulated sessions (tests/support/sim_session.h) are generated once per build tree;
# a new simulator makes other sessions, so a rebuilt library drops the ones kept.
add_custom_command(TARGET efase_sim POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E rm -rf "${CMAKE_BINARY_DIR}/test-cache"
  COMMENT "simulator rebuilt: dropping the tests' cached sessions")
