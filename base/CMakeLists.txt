efase_add_library(base SOURCES frame_buffer.cc png.cc sha256.cc text.cc)
