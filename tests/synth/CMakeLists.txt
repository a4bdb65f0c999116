efase_add_test(synth
  SOURCES
    small_library.cc
    session_database.cc
    search_test.cc
    concatenate_test.cc
    synthesizer_test.cc
    repetition_floor_test.cc
    actors_test.cc
    nonspeech_test.cc
  DEPS efase::synth efase_test_model
)

# The library_snapshot_fuzz seeds (tests/fuzz/seeds/library), written by hand when the snapshot
# format changes.
add_executable(make_library_seeds make_library_seeds.cc small_library.cc)
target_link_libraries(make_library_seeds PRIVATE efase::synth GTest::gtest)
