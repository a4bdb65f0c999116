find_package(Eigen3 3.3 REQUIRED NO_MODULE)
efase_add_test(ingest
  SOURCES
    gap_fill_test.cc
    outliers_test.cc
    head_motion_test.cc
    clean_test.cc
    recorder_test.cc
    take_video_test.cc
    session_truth.cc
    session_metrics.cc
  DEPS efase::ingest efase::sim efase_test_sim Eigen3::Eigen
)
