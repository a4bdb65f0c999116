efase_add_library(base SOURCES text.cc)
