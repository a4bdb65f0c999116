# The tests' and benchmarks' HTTP client (cpp-httplib), talking to the stage server as a
# program from elsewhere would.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
# Readers and writers of pictures and video that are not ours (libpng, libjpeg and OpenCV's AVI
# code, through OpenCV's imgcodecs and videoio): the tests check the project's files with them.
find_package(EfaseOpenCV REQUIRED)
if(NOT TARGET EfaseOpenCV::imgcodecs OR NOT TARGET EfaseOpenCV::videoio)
  message(FATAL_ERROR "the tests need OpenCV's imgcodecs and videoio (libopencv-imgcodecs-dev, "
                      "libopencv-videoio-dev)")
endif()

if(EFASE_TESTS)
  # The test run's private PostgreSQL server: a fresh cluster in a short folder of /tmp (a Unix
  # socket's path must stay under 108 bytes), started before the tests that need it, stopped
  # after them.
  string(MD5 build_hash "${CMAKE_BINARY_DIR}")
  string(SUBSTRING "${build_hash}" 0 10 build_hash)
  set(EFASE_TEST_POSTGRES_DIR "/tmp/efase-pg-${build_hash}")
  set(EFASE_TEST_POSTGRES_URL "postgresql:///postgres?host=${EFASE_TEST_POSTGRES_DIR}&user=efase"
      PARENT_SCOPE)
  set(EFASE_TEST_POSTGRES_URL "postgresql:///postgres?host=${EFASE_TEST_POSTGRES_DIR}&user=efase")
  add_test(NAME postgres_server_start
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/pg-test-server start ${EFASE_TEST_POSTGRES_DIR})
  set_tests_properties(postgres_server_start PROPERTIES FIXTURES_SETUP postgres TIMEOUT 120)
  add_test(NAME postgres_server_stop
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/pg-test-server stop ${EFASE_TEST_POSTGRES_DIR})
  set_tests_properties(postgres_server_stop PROPERTIES FIXTURES_CLEANUP postgres)
  add_library(efase_test_support STATIC support/test_support.cc)
  target_link_libraries(efase_test_support PUBLIC nlohmann_json::nlohmann_json GTest::gtest GTest::gmock)
  target_compile_definitions(efase_test_support
                             PRIVATE EFASE_SHARED_DATA_DEFAULT="${EFASE_SHARED_DATA}")
  add_library(efase_test_sim STATIC support/sim_session.cc)
  target_link_libraries(efase_test_sim PUBLIC efase::sim GTest::gtest)
  target_compile_definitions(efase_test_sim
                             PRIVATE EFASE_TEST_CACHE_DIR="${CMAKE_BINARY_DIR}/test-cache")
  # The sessions kept there are made by the simulator and what it writes with: when any of those
  # libraries is built anew, the kept sessions are dropped (and made again when asked for).
  add_custom_command(
    OUTPUT "${CMAKE_BINARY_DIR}/test-cache.stamp"
    COMMAND ${CMAKE_COMMAND} -E rm -rf "${CMAKE_BINARY_DIR}/test-cache"
    COMMAND ${CMAKE_COMMAND} -E touch "${CMAKE_BINARY_DIR}/test-cache.stamp"
    DEPENDS efase_sim efase_face efase_devices efase_align efase_base
    COMMENT "the simulator changed: dropping the tests' kept sessions")
  add_custom_target(efase_test_cache DEPENDS "${CMAKE_BINARY_DIR}/test-cache.stamp")
  add_dependencies(efase_test_sim efase_test_cache)
  # A small simulated session's motion database, shared by the store, pipeline, synthesis and
  # preview tests.
  add_library(efase_test_model STATIC support/model_fixture.cc)
  target_link_libraries(efase_test_model PUBLIC efase::pipeline efase_test_sim GTest::gtest)
  # Fresh databases on the test run's private PostgreSQL server.
  add_library(efase_test_postgres STATIC support/postgres.cc)
  target_link_libraries(efase_test_postgres PUBLIC efase::store GTest::gtest)
  # The store's suites run on both engines (support/engines.h).
  add_library(efase_test_engines STATIC support/engines.cc)
  target_link_libraries(efase_test_engines PUBLIC efase_test_model efase_test_postgres)
  add_subdirectory(base)
  add_subdirectory(devices)
  add_subdirectory(app)
  add_subdirectory(sim)
  add_subdirectory(ingest)
  add_subdirectory(align)
  add_subdirectory(database)
  add_subdirectory(store)
  add_subdirectory(pipeline)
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
  # The stage page on a replayed Motive session (needs ../shared/data/natnet).
  if(EXISTS "${EFASE_SHARED_DATA}/natnet/motive-2.1/traffic.pcapng")
    add_test(NAME Browser.StagePageOnNatNet
             COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/stage_natnet_test.mjs $<TARGET_FILE:efase>
                     ${CMAKE_BINARY_DIR}/browser/stage_natnet
                     ${EFASE_SHARED_DATA}/natnet/motive-2.1/traffic.pcapng
                     ${EFASE_SHARED_DATA}/trc/Knee.trc)
    set_tests_properties(Browser.StagePageOnNatNet PROPERTIES TIMEOUT 300 RESOURCE_LOCK browser)
  endif()
  add_test(NAME Browser.HostileNames
           COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/hostile_names_test.mjs $<TARGET_FILE:efase>
                   ${CMAKE_BINARY_DIR}/browser/hostile_names)
  set_tests_properties(Browser.HostileNames PROPERTIES TIMEOUT 300 RESOURCE_LOCK browser)
  # The module rule: no module includes a header of a module above it (scripts/check-deps).
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  add_test(NAME Layout.ModulesIncludeOnlyWhatTheyMayUse
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check-deps ${PROJECT_SOURCE_DIR})
  add_test(NAME Layout.CheckDepsRefusesAnIncludeFromAbove
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_deps_test.py
                   ${PROJECT_SOURCE_DIR}/scripts/check-deps)
  # No function of the modules over 80 lines (scripts/check-function-length).
  add_test(NAME Layout.NoFunctionOver80Lines
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check-function-length
                   ${PROJECT_SOURCE_DIR})
  add_test(NAME Layout.CheckFunctionLengthNamesALongOne
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_function_length_test.py
                   ${PROJECT_SOURCE_DIR}/scripts/check-function-length)
  # The UI's and the browser tests' JavaScript, CSS and HTML as prettier formats them (width 100,
  # preview/web/.prettierrc.json); `npx prettier --write` in preview/web fixes a difference.
  add_test(NAME Web.FormattedByPrettier
           COMMAND ${PROJECT_SOURCE_DIR}/preview/web/node_modules/.bin/prettier
                   --config ${PROJECT_SOURCE_DIR}/preview/web/.prettierrc.json --check
                   "preview/web/js/*.js" "preview/web/css/*.css" "preview/web/*.html"
                   "tests/browser/*.mjs"
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  add_test(NAME Web.PagesShareTheirHead
           COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/pages_head_test.mjs)
  add_test(NAME Web.AlignModel COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/align_model_test.mjs)
  add_test(NAME Browser.AlignmentEditor
           COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/editor_test.mjs $<TARGET_FILE:efase>
                   ${CMAKE_BINARY_DIR}/browser/editor)
  set_tests_properties(Browser.AlignmentEditor PROPERTIES TIMEOUT 300 RESOURCE_LOCK browser)
  add_test(NAME Browser.AlignmentReview
           COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/browser/align_review_test.mjs $<TARGET_FILE:efase>
                   ${CMAKE_BINARY_DIR}/browser/align_review)
  set_tests_properties(Browser.AlignmentReview PROPERTIES TIMEOUT 300 RESOURCE_LOCK browser)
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
if(EFASE_TESTS OR EFASE_BENCHMARKS)
  # Synthetic voices with their true phone times (festival, flite), for the aligner's tests and
  # its benchmark.
  add_library(efase_test_voices STATIC support/test_voices.cc)
  target_link_libraries(efase_test_voices PUBLIC efase::align)
endif()
if(EFASE_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(EFASE_FUZZ)
  add_subdirectory(fuzz)
endif()
