efase_add_test(app
  SOURCES cli_support.cc cli_test.cc ingest_cli_test.cc align_cli_test.cc db_cli_test.cc
    synth_cli_support.cc synth_cli_test.cc eval_cli_test.cc face_cli_test.cc stream_cli_test.cc
  DEPS efase::devices efase::pipeline efase::face efase_test_sim efase_test_voices)
target_compile_definitions(app_test PRIVATE EFASE_BINARY="$<TARGET_FILE:efase>")
add_dependencies(app_test efase)
# The folder of the scripts beside the test (scikit-learn's Isomap), as an absolute path.
set_source_files_properties(db_cli_test.cc PROPERTIES
  COMPILE_DEFINITIONS EFASE_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
