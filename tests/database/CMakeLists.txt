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
