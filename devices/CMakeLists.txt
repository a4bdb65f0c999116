efase_add_library(devices
  SOURCES
    take.cc
    c3d_parameters.cc
    c3d_reader.cc
    c3d_writer.cc
    trc.cc
    motion_file.cc
  PUBLIC_DEPS efase::base
)
