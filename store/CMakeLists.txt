find_package(SQLite3 REQUIRED)
find_package(PostgreSQL REQUIRED)
# The Store interface and its two engines (SQLite, PostgreSQL) over one SqlConnection: schema and
# migrations, copying, locks, the change log. SQLite and libpq stay inside this folder's .cc files.
efase_add_library(store
  SOURCES
    sql_connection.cc
    sqlite_connection.cc
    postgres_connection.cc
    libpq.cc
    store.cc
    store_rows.cc
    store_schema.cc
    schema_postgres.cc
    store_takes.cc
    store_take_reads.cc
    store_alignments.cc
    store_recordings.cc
    store_recording_sink.cc
    store_watch.cc
    store_changes.cc
    store_faces.cc
    store_locks.cc
    store_copy.cc
    store_model.cc
    store_nodes.cc
    store_maps.cc
    alignments.cc
  PUBLIC_DEPS efase::database efase::ingest efase::align efase::devices nlohmann_json::nlohmann_json
  PRIVATE_DEPS SQLite::SQLite3 Threads::Threads ${CMAKE_DL_LIBS}
)
# libpq's headers only: the library is loaded when a PostgreSQL database is first opened
# (store/libpq.h), so commands that never use one do not pay for it.
target_include_directories(efase_store SYSTEM PRIVATE ${PostgreSQL_INCLUDE_DIRS})
