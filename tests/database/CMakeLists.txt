find_package(SQLite3 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# Writes to a store until the kill test kills it.
add_executable(store_crash_writer store_crash_writer.cc)
target_link_libraries(store_crash_writer PRIVATE efase::database)

# A small simulated session's motion database, shared by the database and synthesis tests.
add_library(efase_test_model STATIC model_fixture.cc)
target_link_libraries(efase_test_model PUBLIC efase::database efase_test_sim GTest::gtest)

# Fresh databases on the test run's private PostgreSQL server.
add_library(efase_test_postgres STATIC ../support/postgres.cc)
target_link_libraries(efase_test_postgres PUBLIC efase::database GTest::gtest)

# The store's suites run on both engines (engines.h).
add_library(efase_test_engines STATIC engines.cc)
target_link_libraries(efase_test_engines PUBLIC efase_test_model efase_test_postgres)

# The whole program needs the server.
efase_add_test(database POSTGRES
  SOURCES
    store_test.cc
    store_alignments_test.cc
    store_recordings_test.cc
    store_crash_test.cc
    store_concurrency_test.cc
    store_changes_test.cc
    isomap_test.cc
    map_image_test.cc
    triangulation_test.cc
    motion_nodes_test.cc
    pca_test.cc
    rebuild_test.cc
    store_model_test.cc
    folder_ingest_test.cc
    face_models_test.cc
    auto_alignments_test.cc
  DEPS efase::database efase_test_engines efase::sim SQLite::SQLite3
)
# What is PostgreSQL's own: its connection, refusals, and whole sessions compared with SQLite.
efase_add_test(database_pg POSTGRES
  SOURCES postgres_connection_test.cc postgres_store_test.cc
  DEPS efase::database efase_test_engines
)

target_compile_definitions(database_test
                           PRIVATE EFASE_STORE_CRASH_WRITER="$<TARGET_FILE:store_crash_writer>")
add_dependencies(database_test store_crash_writer)
