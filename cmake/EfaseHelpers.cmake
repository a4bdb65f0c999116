# Helpers that give every module the same shape: one static library per folder
# (efase_<folder>, alias efase::<folder>), one GoogleTest executable per tested folder.

function(efase_set_warnings_and_sanitizers)
  add_compile_options(-Wall -Wextra -Werror)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    # GCC 12 reports -Wrestrict inside libstdc++'s std::string concatenation at -O3 (GCC bug
    # 105329, fixed in 13), a false positive on correct code.
    add_compile_options(-Wno-restrict)
  endif()
  set(san "")
  if(EFASE_ASAN)
    list(APPEND san address)
  endif()
  if(EFASE_UBSAN)
    list(APPEND san undefined)
  endif()
  if(EFASE_TSAN)
    list(APPEND san thread)
  endif()
  if(san)
    list(JOIN san "," san_list)
    add_compile_options(-fsanitize=${san_list} -fno-omit-frame-pointer -fno-sanitize-recover=all)
    add_link_options(-fsanitize=${san_list})
  endif()
endfunction()

# efase_add_library(<folder> SOURCES a.cc b.cc PUBLIC_DEPS ... PRIVATE_DEPS ...)
function(efase_add_library folder)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  set(target efase_${folder})
  add_library(${target} STATIC ${ARG_SOURCES})
  add_library(efase::${folder} ALIAS ${target})
  target_include_directories(${target} PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()

# efase_add_test(<folder> [POSTGRES] SOURCES a_test.cc ... DEPS ...): tests/<folder> ->
# <folder>_test. POSTGRES: its tests need the test run's private PostgreSQL server (the CTest
# fixture `postgres` of tests/CMakeLists.txt; its URL in EFASE_TEST_POSTGRES).
function(efase_add_test folder)
  cmake_parse_arguments(ARG "POSTGRES" "" "SOURCES;DEPS" ${ARGN})
  set(target ${folder}_test)
  add_executable(${target} ${ARG_SOURCES})
  # The suites' own code is glue around the libraries' (which keep the build type's flags):
  # optimizing it less halves its compile time, the suites' run time does not change.
  if(CMAKE_BUILD_TYPE STREQUAL "Release")
    target_compile_options(${target} PRIVATE -O1)
  endif()
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} efase_test_support GTest::gtest GTest::gtest_main)
  if(ARG_POSTGRES)
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60
                         PROPERTIES ENVIRONMENT "EFASE_TEST_POSTGRES=${EFASE_TEST_POSTGRES_URL}"
                                    FIXTURES_REQUIRED postgres)
  else()
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60
                         PROPERTIES ENVIRONMENT "EFASE_SHARED_DATA=${EFASE_SHARED_DATA}")
  endif()
endfunction()
