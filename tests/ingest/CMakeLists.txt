efase_add_test(ingest
  SOURCES
    gap_fill_test.cc
    outliers_test.cc
    head_motion_test.cc
    clean_test.cc
    recorder_test.cc
  DEPS efase::ingest efase::sim
)
