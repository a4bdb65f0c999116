find_package(SQLite3 REQUIRED)
find_package(PostgreSQL REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CGAL REQUIRED)
find_package(EfaseOpenCV REQUIRED)
efase_add_library(database
  SOURCES
    sql_connection.cc
    sqlite_connection.cc
    postgres_connection.cc
    store.cc
    store_alignments.cc
    store_recording_sink.cc
    store_recordings.cc
    store_watch.cc
    store_changes.cc
    store_faces.cc
    store_locks.cc
    store_copy.cc
    face_models.cc
    store_rows.cc
    store_schema.cc
    store_take_reads.cc
    store_takes.cc
    importer.cc
    folder_ingest.cc
    alignments.cc
    auto_alignments.cc
    pictures.cc
    isomap.cc
    isomap_graph.cc
    isomap_mds.cc
    isomap_neighbours.cc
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
    reports.cc
  PUBLIC_DEPS efase::devices efase::ingest efase::align efase::face Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE_DEPS SQLite::SQLite3 PostgreSQL::PostgreSQL Threads::Threads
)
# CGAL and OpenCV are needed by one .cc each; their headers stay there. CGAL's target would
# compile every source of the library with its flags (-frounding-math, which slows the numeric
# code of the other files): only triangulation.cc gets them, the library gets CGAL's links.
target_link_libraries(efase_database PRIVATE EfaseOpenCV::opencv)
foreach(property COMPILE_DEFINITIONS COMPILE_OPTIONS)  # its headers are in /usr/include
  get_target_property(cgal_values CGAL::CGAL INTERFACE_${property})
  if(cgal_values)
    set_property(SOURCE triangulation.cc APPEND PROPERTY ${property} ${cgal_values})
  endif()
endforeach()
get_target_property(cgal_links CGAL::CGAL INTERFACE_LINK_LIBRARIES)
if(cgal_links)
  target_link_libraries(efase_database PRIVATE ${cgal_links})
endif()
