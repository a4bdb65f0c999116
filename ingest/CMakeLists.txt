find_package(Eigen3 3.3 REQUIRED NO_MODULE)
efase_add_library(ingest
  SOURCES
    edits.cc
    gap_fill.cc
    swaps.cc
    spikes.cc
    head_motion.cc
    markers.cc
    clean.cc
    recorder.cc
    take_video.cc
  PUBLIC_DEPS efase::devices
  PRIVATE_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads
)
