efase_add_test(base SOURCES frame_buffer_test.cc plot_test.cc png_test.cc sha256_test.cc status_test.cc text_test.cc
  DEPS efase::base ZLIB::ZLIB EfaseOpenCV::imgcodecs)
