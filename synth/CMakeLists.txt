find_package(Eigen3 3.3 REQUIRED NO_MODULE)
efase_add_library(synth
  SOURCES
    library.cc
    library_snapshot.cc
    library_format.cc
    costs.cc
    search.cc
    pruned_search.cc
    passes.cc
    input.cc
    concatenate.cc
    synthesizer.cc
    export.cc
    evaluate.cc
    actors.cc
  PUBLIC_DEPS efase::store efase::database efase::align efase::devices
  PRIVATE_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads
)
