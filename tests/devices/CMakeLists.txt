efase_add_test(devices
  SOURCES
    take_test.cc
    head_pose_test.cc
    c3d_reader_test.cc
    c3d_writer_test.cc
    trc_test.cc
    motion_file_test.cc
    marker_stream_test.cc
    natnet_test.cc
    packet_capture_test.cc
    marker_source_test.cc
    watch_folder_test.cc
    v4l2_camera_test.cc
    avi_test.cc
    other_labs_test.cc
  DEPS efase::devices EfaseOpenCV::videoio
)
