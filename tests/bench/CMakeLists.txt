# Google Benchmark targets: one executable per *_bench.cc, linking xins_engine and
# benchmark_main (store_bench, route_bench: xins_mapstore too; limits_bench: xins_server), written to ${CMAKE_BINARY_DIR}/bench. Built
# only with XINS_BUILD_BENCHMARKS.
if(XINS_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB XINS_BENCH_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
  foreach(f ${XINS_BENCH_SRCS})
    get_filename_component(name ${f} NAME_WE)
    add_executable(${name} ${f})
    target_link_libraries(${name} PRIVATE xins_engine benchmark::benchmark_main)
    target_compile_definitions(${name} PRIVATE XINS_SHARED_DIR="${XINS_SHARED_DIR}")
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
  endforeach()
  target_link_libraries(store_bench PRIVATE xins_mapstore)
  target_link_libraries(route_bench PRIVATE xins_mapstore)
  target_link_libraries(limits_bench PRIVATE xins_server)
endif()
