# The motion database's mathematics: Isomap (against scikit-learn), map pictures, triangulation
# and picking, motion nodes, PCA.
efase_add_test(database
  SOURCES
    isomap_test.cc
    map_image_test.cc
    triangulation_test.cc
    motion_nodes_test.cc
    pca_test.cc
  DEPS efase::database
)
# The folder of the scripts beside the test (scikit-learn's Isomap), as an absolute path: the
# test runs in the build tree, and __FILE__ may be relative to where it was compiled.
set_source_files_properties(isomap_test.cc PROPERTIES
  COMPILE_DEFINITIONS EFASE_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
