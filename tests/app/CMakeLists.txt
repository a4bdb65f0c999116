efase_add_test(app SOURCES cli_test.cc DEPS efase::devices)
target_compile_definitions(app_test PRIVATE EFASE_BINARY="$<TARGET_FILE:efase>")
add_dependencies(app_test efase)
