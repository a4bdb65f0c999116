efase_add_library(base SOURCES clock.cc frame_buffer.cc plot.cc png.cc sha256.cc text.cc
  PRIVATE_DEPS ZLIB::ZLIB Freetype::Freetype)
