efase_add_test(preview
  SOURCES preview_fixture.cc events_test.cc jobs_test.cc server_test.cc editor_routes_test.cc editor_audio_test.cc animator_routes_test.cc stage_trigger_test.cc face_routes_test.cc
  DEPS efase::preview efase::align efase::sim efase_test_model PkgConfig::HTTPLIB
)
