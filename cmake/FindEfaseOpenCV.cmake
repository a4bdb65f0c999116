# OpenCV's core, imgproc and imgcodecs from Debian's per-module -dev packages. Those packages
# ship no OpenCVConfig.cmake (only the libopencv-dev meta package, which pulls in every OpenCV
# module, does), so the libraries are found directly. Defines EfaseOpenCV::opencv.
find_path(EFASE_OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4)
set(efase_opencv_libs "")
foreach(part core imgproc imgcodecs)
  find_library(EFASE_OPENCV_${part}_LIBRARY opencv_${part})
  list(APPEND efase_opencv_libs "${EFASE_OPENCV_${part}_LIBRARY}")
endforeach()
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(EfaseOpenCV DEFAULT_MSG EFASE_OPENCV_INCLUDE_DIR
                                  EFASE_OPENCV_core_LIBRARY EFASE_OPENCV_imgproc_LIBRARY
                                  EFASE_OPENCV_imgcodecs_LIBRARY)
if(EfaseOpenCV_FOUND AND NOT TARGET EfaseOpenCV::opencv)
  add_library(EfaseOpenCV::opencv INTERFACE IMPORTED)
  target_include_directories(EfaseOpenCV::opencv SYSTEM INTERFACE "${EFASE_OPENCV_INCLUDE_DIR}")
  target_link_libraries(EfaseOpenCV::opencv INTERFACE ${efase_opencv_libs})
endif()
# OpenCV's videoio (from libopencv-videoio-dev) for the reference camera's video files: a target
# of its own, so only the library that writes and reads video links it.
find_library(EFASE_OPENCV_videoio_LIBRARY opencv_videoio)
if(EfaseOpenCV_FOUND AND EFASE_OPENCV_videoio_LIBRARY AND NOT TARGET EfaseOpenCV::videoio)
  add_library(EfaseOpenCV::videoio INTERFACE IMPORTED)
  target_link_libraries(EfaseOpenCV::videoio INTERFACE EfaseOpenCV::opencv
                        "${EFASE_OPENCV_videoio_LIBRARY}")
endif()
