find_package(SQLite3 REQUIRED)
efase_add_library(database
  SOURCES
    store.cc
  PUBLIC_DEPS efase::devices efase::ingest
  PRIVATE_DEPS SQLite::SQLite3 nlohmann_json::nlohmann_json
)
