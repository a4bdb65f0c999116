find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CGAL REQUIRED)
find_package(EfaseOpenCV REQUIRED)
# The paper's motion database as mathematics (sections 3–5): motion nodes, incremental PCA,
# Isomap, map pictures, Delaunay picking. No SQL: store/ keeps what these compute.
efase_add_library(database
  SOURCES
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
  PUBLIC_DEPS efase::devices efase::align Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE_DEPS Threads::Threads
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
