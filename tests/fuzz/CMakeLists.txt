# libFuzzer targets, one per reader (C3D, TRC, the camera's AVI files, the marker stream, NatNet packets
# and packet captures, the ingest's JSON, alignments, the node library's snapshot,
# synthesis input, the stage devices' trigger specs and tags files, and the face models' glTF,
# OBJ and marker correspondence files, the acoustic model's files, and the stage server's
# request targets and byte ranges).
# Built only with -DEFASE_FUZZ=ON and clang. Each is also a CTest test that runs the fuzzer for a
# short bounded time on a seed corpus of real files;
# longer runs by hand: build-fuzz/tests/fuzz/<name> -max_total_time=600 <corpus dirs>.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "EFASE_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++)")
endif()
set(EFASE_FUZZ_SECONDS 10 CACHE STRING "Seconds each fuzzer runs in the test suite")

# efase_add_fuzzer(<name> SOURCE <file> DEPS <libs> SEEDS <dirs...> [SEED_COMMAND <cmd...>])
# SEED_COMMAND (a program, then its arguments) runs before the fuzzer with the scratch corpus
# folder inserted as its first argument.
function(efase_add_fuzzer name)
  cmake_parse_arguments(ARG "" "SOURCE" "DEPS;SEEDS;SEED_COMMAND" ${ARGN})
  add_executable(${name} ${ARG_SOURCE})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  # A scratch corpus per run (seeded from the real files), so the source tree stays untouched.
  # Seed folders that are not there (../shared/data beside a clone on its own) are left out.
  set(seeds "")
  foreach(dir IN LISTS ARG_SEEDS)
    if(EXISTS "${dir}")
      list(APPEND seeds "${dir}")
    endif()
  endforeach()
  set(corpus "${CMAKE_CURRENT_BINARY_DIR}/${name}_corpus")
  add_test(NAME ${name}
           COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1
                   "$<TARGET_FILE:${name}>" -max_total_time=${EFASE_FUZZ_SECONDS} -rss_limit_mb=2048
                   -malloc_limit_mb=1024 -max_len=65536 -timeout=10 -print_final_stats=1
                   "${corpus}" ${seeds})
  set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED ${name}_corpus TIMEOUT 300)
  if(ARG_SEED_COMMAND)
    list(POP_FRONT ARG_SEED_COMMAND seed_program)
    add_test(NAME ${name}_corpus_setup COMMAND ${seed_program} "${corpus}" ${ARG_SEED_COMMAND})
  else()
    add_test(NAME ${name}_corpus_setup COMMAND ${CMAKE_COMMAND} -E make_directory "${corpus}")
  endif()
  set_tests_properties(${name}_corpus_setup PROPERTIES FIXTURES_SETUP ${name}_corpus)
endfunction()

add_executable(make_c3d_seeds make_c3d_seeds.cc)
target_link_libraries(make_c3d_seeds PRIVATE efase::devices)
file(GLOB shared_c3d_files "${EFASE_SHARED_DATA}/c3d/*.c3d")  # data, not sources
efase_add_fuzzer(c3d_fuzz SOURCE c3d_fuzz.cc DEPS efase::devices
                 SEEDS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/c3d"
                 SEED_COMMAND "$<TARGET_FILE:make_c3d_seeds>" ${shared_c3d_files})
efase_add_fuzzer(trc_fuzz SOURCE trc_fuzz.cc DEPS efase::devices
                 SEEDS "${EFASE_SHARED_DATA}/trc" "${CMAKE_CURRENT_SOURCE_DIR}/seeds/trc")
efase_add_fuzzer(avi_fuzz SOURCE avi_fuzz.cc DEPS efase::devices
                 SEEDS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/avi")
efase_add_fuzzer(marker_stream_fuzz SOURCE marker_stream_fuzz.cc DEPS efase::devices
                 SEEDS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/marker_stream")
# The readers of what an ingest is asked for, without the rest of the pipeline (and so without
# the store and the motion database behind it).
efase_add_fuzzer(session_fuzz SOURCE session_fuzz.cc DEPS efase::ingest
                 SEEDS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/session")
efase_add_fuzzer(align_fuzz SOURCE align_fuzz.cc DEPS efase::align
                 SEEDS "${EFASE_SHARED_DATA}/festival" "${EFASE_SHARED_DATA}/textgrid"
                       "${CMAKE_CURRENT_SOURCE_DIR}/seeds/align")
efase_add_fuzzer(synth_input_fuzz SOURCE synth_input_fuzz.cc DEPS efase::align
                 SEEDS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/synth" "${EFASE_SHARED_DATA}/festival")
efase_add_fuzzer(stage_input_fuzz SOURCE stage_input_fuzz.cc DEPS efase::devices
                 SEEDS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/stage")
foreach(fuzzer session_fuzz stage_input_fuzz)
  # The items' reader, and the phone set it checks non-speech kinds against.
  target_sources(${fuzzer} PRIVATE ${PROJECT_SOURCE_DIR}/pipeline/import_items.cc
                                   ${PROJECT_SOURCE_DIR}/align/phone_set.cc)
  target_link_libraries(${fuzzer} PRIVATE nlohmann_json::nlohmann_json)
endforeach()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# Only the synthesis input's readers (and the cost weights'), not the search behind them.
target_sources(synth_input_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/synth/input.cc
                                       ${PROJECT_SOURCE_DIR}/synth/costs.cc)
target_link_libraries(synth_input_fuzz PRIVATE Eigen3::Eigen)
efase_add_fuzzer(face_fuzz SOURCE face_fuzz.cc DEPS efase::face
                 SEEDS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/face")
efase_add_fuzzer(http_request_fuzz SOURCE http_request_fuzz.cc DEPS efase::base
                 SEEDS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/http")
# Only the request-text reader, not the whole server (whose transport is Beast's parser).
target_sources(http_request_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/preview/http_text.cc)
efase_add_fuzzer(acoustic_model_fuzz SOURCE acoustic_model_fuzz.cc DEPS efase::align
                 SEED_COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/acoustic_model_seeds.sh")
# The snapshot's format check alone (synth/library_format.cc depends on nothing else).
efase_add_fuzzer(library_snapshot_fuzz SOURCE library_snapshot_fuzz.cc DEPS efase::base
                 SEEDS "${CMAKE_CURRENT_SOURCE_DIR}/seeds/library")
target_sources(library_snapshot_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/synth/library_format.cc)
# The NatNet decoder and the capture reader on the same bytes. Seeds: the Motive 1.5 / 1.7
# packets of ../shared/data, and single packets and the first blocks of the Motive 2.1 capture
# there (mje-nz/python_natnet test data, BSD-3-Clause), small enough for -max_len.
efase_add_fuzzer(natnet_fuzz SOURCE natnet_fuzz.cc DEPS efase::devices
                 SEEDS "${EFASE_SHARED_DATA}/natnet/motive-1.5-1.7"
                       "${CMAKE_CURRENT_SOURCE_DIR}/seeds/natnet")
