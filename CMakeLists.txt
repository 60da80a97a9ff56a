cmake_minimum_required(VERSION 3.22)
project(xins VERSION 0.1.0 LANGUAGES CXX C)

# ---- options --------------------------------------------------------------
option(XINS_BUILD_TESTS "Build the test suite" ON)
option(XINS_BUILD_BENCHMARKS "Build Google Benchmark targets" ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# Sanitizers (issue 7): e.g. -DXINS_SANITIZE=address,undefined (`make test-sanitize`) or thread.
# UBSan findings abort (-fno-sanitize-recover), so a finding fails its test.
set(XINS_SANITIZE "" CACHE STRING "Comma-separated -fsanitize= list; empty for none")
if(XINS_SANITIZE)
  add_compile_options(-fsanitize=${XINS_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${XINS_SANITIZE})
  message(STATUS "xins: sanitizers ${XINS_SANITIZE}")
endif()
# libFuzzer targets (tests/fuzz); needs clang. Everything gets the coverage instrumentation the
# fuzzers steer by; only the fuzz targets link libFuzzer's main.
option(XINS_FUZZ "Build tests/fuzz as libFuzzer targets (clang)" OFF)
if(XINS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "XINS_FUZZ needs clang: configure with CC=clang CXX=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# ---- dependencies (Debian bookworm packages; see scripts/install-deps.sh) ----
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 2.1 CONFIG REQUIRED)  # the command lines of xinsd and the tools
find_package(OpenSSL REQUIRED)  # HTTPS (Boost.Asio ssl); gRPC brings its own TLS
find_package(PkgConfig REQUIRED)
pkg_check_modules(HIREDIS REQUIRED IMPORTED_TARGET hiredis>=0.14)  # the fleet's Redis
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

# Tests use Debian's python3 (which has python3-grpcio), not whatever python3 is first on PATH.
find_program(XINS_PYTHON3 python3 HINTS /usr/bin NO_DEFAULT_PATH)
if(NOT XINS_PYTHON3)
  find_program(XINS_PYTHON3 python3 REQUIRED)
endif()

# The team's shared data (recorded walks, floor plans): ../shared beside the checkout, else
# /work/shared (a clone elsewhere on a team machine). Tests that need it say so when it is absent.
set(_xins_shared ${PROJECT_SOURCE_DIR}/../shared)
if(NOT EXISTS ${_xins_shared}/data AND EXISTS /work/shared/data)
  set(_xins_shared /work/shared)
endif()
get_filename_component(_xins_shared ${_xins_shared} ABSOLUTE)
set(XINS_SHARED_DIR ${_xins_shared} CACHE PATH "Shared data directory (data/ilc20, tools)")
message(STATUS "xins: shared data in ${XINS_SHARED_DIR}")

if(XINS_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
endif()

# xins_add_test(NAME name SOURCES a.cc b.cc LIBS lib1 lib2 [LABELS l])
# One GoogleTest executable per test file set, registered with ctest.
function(xins_add_test)
  cmake_parse_arguments(T "" "NAME" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  set_target_properties(${T_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  # Tests find real data under XINS_SHARED_DIR (e.g. XINS_SHARED_DIR "/data/ilc20/site2").
  target_compile_definitions(${T_NAME} PRIVATE XINS_SHARED_DIR="${XINS_SHARED_DIR}")
  add_test(NAME ${T_NAME} COMMAND ${T_NAME})
  if(T_LABELS)
    set_tests_properties(${T_NAME} PROPERTIES LABELS "${T_LABELS}")
  endif()
endfunction()

# xins_add_tests_in(DIR LIBS lib1 lib2): one test per DIR/**/*_test.cc, named after the file.
function(xins_add_tests_in)
  cmake_parse_arguments(T "" "DIR" "LIBS" ${ARGN})
  file(GLOB_RECURSE files CONFIGURE_DEPENDS ${T_DIR}/*_test.cc)
  foreach(f ${files})
    get_filename_component(name ${f} NAME_WE)
    xins_add_test(NAME ${name} SOURCES ${f} LIBS ${T_LIBS})
  endforeach()
endfunction()

# ---- modules: engine <- mapstore <- server; clients use proto + engine --------
add_subdirectory(proto)
add_subdirectory(engine)
add_subdirectory(mapstore)
add_subdirectory(server)
add_subdirectory(clients)
if(XINS_BUILD_TESTS)
  add_subdirectory(tests)
endif()
