find_package(EfaseOpenCV REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
efase_add_library(devices
  SOURCES
    take.cc
    c3d_parameters.cc
    c3d_reader.cc
    c3d_writer.cc
    head_pose.cc
    trc_format.cc
    trc_reader.cc
    trc_writer.cc
    motion_file.cc
    marker_stream.cc
    natnet.cc
    packet_capture.cc
    marker_source.cc
    frame_queue.cc
    tcp_marker_source.cc
    natnet_receiver.cc
    natnet_marker_source.cc
    watch_folder.cc
    camera.cc
    v4l2_camera.cc
    avi.cc
    video_codec.cc
    trigger.cc
    usb_trigger.cc
  PUBLIC_DEPS efase::base
  PRIVATE_DEPS Threads::Threads EfaseOpenCV::opencv PkgConfig::TURBOJPEG PkgConfig::LIBUSB
)
