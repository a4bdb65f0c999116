# OpenCV from Debian's per-module -dev packages. Those packages ship no OpenCVConfig.cmake (only
# the libopencv-dev meta package, which pulls in every OpenCV module, does), so the libraries
# are found directly.
#   EfaseOpenCV::opencv     core and imgproc: the motion database's map pictures, scaling
#                           camera frames. What the efase program links.
#   EfaseOpenCV::imgcodecs  libpng and libjpeg through OpenCV, and
#   EfaseOpenCV::videoio    OpenCV's AVI reader and writer: for the tests alone, as readers
#                           and writers that are not ours. They load some 200 shared libraries
#                           (ffmpeg, GStreamer, GDAL), which cost every command 0.2 s to start.
find_path(EFASE_OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4)
foreach(part core imgproc imgcodecs videoio)
  find_library(EFASE_OPENCV_${part}_LIBRARY opencv_${part})
endforeach()
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(EfaseOpenCV DEFAULT_MSG EFASE_OPENCV_INCLUDE_DIR
                                  EFASE_OPENCV_core_LIBRARY EFASE_OPENCV_imgproc_LIBRARY)
if(EfaseOpenCV_FOUND AND NOT TARGET EfaseOpenCV::opencv)
  add_library(EfaseOpenCV::opencv INTERFACE IMPORTED)
  target_include_directories(EfaseOpenCV::opencv SYSTEM INTERFACE "${EFASE_OPENCV_INCLUDE_DIR}")
  target_link_libraries(EfaseOpenCV::opencv INTERFACE "${EFASE_OPENCV_core_LIBRARY}"
                        "${EFASE_OPENCV_imgproc_LIBRARY}")
endif()
foreach(part imgcodecs videoio)
  if(EfaseOpenCV_FOUND AND EFASE_OPENCV_${part}_LIBRARY AND NOT TARGET EfaseOpenCV::${part})
    add_library(EfaseOpenCV::${part} INTERFACE IMPORTED)
    target_link_libraries(EfaseOpenCV::${part} INTERFACE EfaseOpenCV::opencv
                          "${EFASE_OPENCV_${part}_LIBRARY}")
  endif()
endforeach()
