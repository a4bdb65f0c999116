efase_add_test(preview POSTGRES
  SOURCES preview_fixture.cc events_test.cc jobs_test.cc server_test.cc server_security_test.cc editor_routes_test.cc editor_audio_test.cc animator_routes_test.cc stage_trigger_test.cc face_routes_test.cc
    change_feed_test.cc ../app/cli_support.cc
  DEPS efase::preview efase::align efase::sim efase_test_model efase_test_engines PkgConfig::HTTPLIB
)
# change_feed_test runs the command line as the other process.
target_compile_definitions(preview_test PRIVATE EFASE_BINARY="$<TARGET_FILE:efase>")
add_dependencies(preview_test efase)
