find_package(Eigen3 3.3 REQUIRED NO_MODULE)
efase_add_library(face
  SOURCES
    mesh.cc
    deformation.cc
  PUBLIC_DEPS efase::base
  PRIVATE_DEPS Eigen3::Eigen
)
