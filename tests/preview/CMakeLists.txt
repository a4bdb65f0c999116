efase_add_test(preview
  SOURCES events_test.cc server_test.cc
  DEPS efase::preview efase_test_model PkgConfig::HTTPLIB
)
