find_package(SQLite3 REQUIRED)

# Writes to a store until the kill test kills it.
add_executable(store_crash_writer store_crash_writer.cc)
target_link_libraries(store_crash_writer PRIVATE efase::store efase::pipeline)

# The store's suites run on both engines (tests/support/engines.h); the whole program needs the
# server.
efase_add_test(store POSTGRES
  SOURCES
    store_test.cc
    store_alignments_test.cc
    store_recordings_test.cc
    store_crash_test.cc
    store_concurrency_test.cc
    store_changes_test.cc
    store_model_test.cc
  DEPS efase::store efase_test_engines efase::sim SQLite::SQLite3
)
# What is PostgreSQL's own: its connection, refusals, and whole sessions compared with SQLite.
efase_add_test(store_pg POSTGRES
  SOURCES postgres_connection_test.cc postgres_store_test.cc
  DEPS efase::store efase_test_engines
)

target_compile_definitions(store_test
                           PRIVATE EFASE_STORE_CRASH_WRITER="$<TARGET_FILE:store_crash_writer>")
add_dependencies(store_test store_crash_writer)
