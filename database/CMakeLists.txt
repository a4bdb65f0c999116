find_package(SQLite3 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CGAL REQUIRED)
find_package(EfaseOpenCV REQUIRED)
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
    isomap.cc
    isomap_graph.cc
    isomap_mds.cc
    isomap_paths.cc
    isomap_tools.cc
    map_image.cc
    triangulation.cc
    point_locator.cc
    motion_nodes.cc
    pca.cc
    store_model.cc
    store_nodes.cc
    store_maps.cc
    rebuild.cc
    rebuild_maps.cc
    motion_model.cc
  PUBLIC_DEPS efase::devices efase::ingest efase::align Eigen3::Eigen
  PRIVATE_DEPS SQLite::SQLite3 nlohmann_json::nlohmann_json Threads::Threads
)
# CGAL and OpenCV are needed by one .cc each; their headers stay there.
target_link_libraries(efase_database PRIVATE CGAL::CGAL EfaseOpenCV::opencv)
