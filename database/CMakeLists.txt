find_package(SQLite3 REQUIRED)
efase_add_library(database
  SOURCES
    sqlite_connection.cc
    store.cc
    store_alignments.cc
    store_recording_sink.cc
    store_recordings.cc
    store_rows.cc
    store_schema.cc
    store_take_reads.cc
    store_takes.cc
    importer.cc
    alignments.cc
    pictures.cc
  PUBLIC_DEPS efase::devices efase::ingest efase::align
  PRIVATE_DEPS SQLite::SQLite3 nlohmann_json::nlohmann_json Threads::Threads
)
