find_package(benchmark REQUIRED)
add_executable(c3d_bench c3d_bench.cc)
target_link_libraries(c3d_bench PRIVATE efase::devices benchmark::benchmark)
add_executable(stream_bench stream_bench.cc)
target_link_libraries(stream_bench PRIVATE efase::sim efase::devices benchmark::benchmark)
add_executable(clean_bench clean_bench.cc)
target_link_libraries(clean_bench PRIVATE efase::ingest efase::sim efase::devices benchmark::benchmark)
add_executable(spectrogram_bench spectrogram_bench.cc)
target_link_libraries(spectrogram_bench PRIVATE efase::align benchmark::benchmark)
add_executable(isomap_bench isomap_bench.cc)
target_link_libraries(isomap_bench PRIVATE efase::database benchmark::benchmark)
add_executable(synth_bench synth_bench.cc)
target_link_libraries(synth_bench PRIVATE efase::synth efase::align benchmark::benchmark)
add_executable(serve_bench serve_bench.cc)
target_link_libraries(serve_bench PRIVATE efase::pipeline benchmark::benchmark PkgConfig::HTTPLIB
                      nlohmann_json::nlohmann_json)
target_compile_definitions(serve_bench PRIVATE EFASE_BINARY="$<TARGET_FILE:efase>")
add_dependencies(serve_bench efase)
add_executable(serve_load_bench serve_load_bench.cc)
target_link_libraries(serve_load_bench PRIVATE benchmark::benchmark PkgConfig::HTTPLIB
                      nlohmann_json::nlohmann_json)
target_compile_definitions(serve_load_bench PRIVATE EFASE_BINARY="$<TARGET_FILE:efase>")
add_dependencies(serve_load_bench efase)
add_executable(store_bench store_bench.cc)
target_link_libraries(store_bench PRIVATE efase::store efase_test_engines GTest::gtest
                      benchmark::benchmark)
add_executable(deform_bench deform_bench.cc)
target_link_libraries(deform_bench PRIVATE efase::face benchmark::benchmark)
add_executable(align_bench align_bench.cc)
target_link_libraries(align_bench PRIVATE efase::align efase::sim efase_test_voices benchmark::benchmark)
# Start-up cost of a command, against programs that do nothing (one linked with the libraries
# efase used to load at start).
find_package(PostgreSQL REQUIRED)
add_executable(startup_bare startup_peer.cc)
add_executable(startup_old_links startup_peer.cc)
target_link_libraries(startup_old_links PRIVATE EfaseOpenCV::videoio EfaseOpenCV::imgcodecs
                      PostgreSQL::PostgreSQL)
target_link_options(startup_old_links PRIVATE -Wl,--no-as-needed)
add_executable(startup_bench startup_bench.cc)
target_link_libraries(startup_bench PRIVATE efase::devices benchmark::benchmark)
target_compile_definitions(startup_bench PRIVATE EFASE_BINARY="$<TARGET_FILE:efase>"
                           STARTUP_BARE="$<TARGET_FILE:startup_bare>"
                           STARTUP_OLD_LINKS="$<TARGET_FILE:startup_old_links>")
add_dependencies(startup_bench efase startup_bare startup_old_links)
add_executable(natnet_bench natnet_bench.cc)
target_link_libraries(natnet_bench PRIVATE efase::sim efase::ingest efase::devices benchmark::benchmark)
# The folder of the script beside the benchmark (scikit-learn's Isomap), as an absolute path.
set_source_files_properties(isomap_bench.cc PROPERTIES
  COMPILE_DEFINITIONS EFASE_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
