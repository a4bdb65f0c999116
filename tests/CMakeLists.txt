if(EFASE_TESTS)
  add_library(efase_test_support STATIC support/test_support.cc)
  target_link_libraries(efase_test_support PUBLIC nlohmann_json::nlohmann_json GTest::gtest)
  target_compile_definitions(efase_test_support
                             PRIVATE EFASE_SHARED_DATA_DEFAULT="${EFASE_SHARED_DATA}")
  add_library(efase_test_sim STATIC support/sim_session.cc)
  target_link_libraries(efase_test_sim PUBLIC efase::sim GTest::gtest)
  target_compile_definitions(efase_test_sim
                             PRIVATE EFASE_TEST_CACHE_DIR="${CMAKE_BINARY_DIR}/test-cache")
  add_subdirectory(base)
  add_subdirectory(devices)
  add_subdirectory(app)
  add_subdirectory(sim)
  add_subdirectory(ingest)
  add_subdirectory(align)
  add_subdirectory(database)
  add_subdirectory(synth)
  add_subdirectory(face)
  add_subdirectory(preview)
  # Browser tests: node drives Debian's Chromium through playwright-core (scripts/setup installs
  # both); each saves its screenshots in build/browser/<name>/.
  add_test(NAME Browser.StagePage
           COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/stage_test.mjs $<TARGET_FILE:efase>
                   ${CMAKE_BINARY_DIR}/browser/stage)
  # One browser at a time: two Chromiums and their servers on two cores starve the live stream.
  set_tests_properties(Browser.StagePage PROPERTIES TIMEOUT 300 RESOURCE_LOCK browser)
  add_test(NAME Web.AlignModel COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/align_model_test.mjs)
  add_test(NAME Browser.AlignmentEditor
           COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/editor_test.mjs $<TARGET_FILE:efase>
                   ${CMAKE_BINARY_DIR}/browser/editor)
  set_tests_properties(Browser.AlignmentEditor PROPERTIES TIMEOUT 300 RESOURCE_LOCK browser)
  add_test(NAME Web.EmotionTrack COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/emotion_track_test.mjs)
  add_test(NAME Browser.IsomapBrowser
           COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/isomap_test.mjs $<TARGET_FILE:efase>
                   ${CMAKE_BINARY_DIR}/browser/isomap)
  set_tests_properties(Browser.IsomapBrowser PROPERTIES TIMEOUT 300 RESOURCE_LOCK browser)
  add_test(NAME Browser.SynthesisPage
           COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/synth_test.mjs $<TARGET_FILE:efase>
                   ${CMAKE_BINARY_DIR}/browser/synth)
  set_tests_properties(Browser.SynthesisPage PROPERTIES TIMEOUT 300 RESOURCE_LOCK browser)
  add_test(NAME Browser.FaceModel
           COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/face_test.mjs $<TARGET_FILE:efase>
                   ${CMAKE_BINARY_DIR}/browser/face)
  set_tests_properties(Browser.FaceModel PROPERTIES TIMEOUT 300 RESOURCE_LOCK browser)
endif()
if(EFASE_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(EFASE_FUZZ)
  add_subdirectory(fuzz)
endif()
