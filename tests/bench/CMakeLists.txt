find_package(benchmark REQUIRED)
add_executable(c3d_bench c3d_bench.cc)
target_link_libraries(c3d_bench PRIVATE efase::devices benchmark::benchmark)
