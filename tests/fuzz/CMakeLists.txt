# libFuzzer targets (issue 7). With -DXINS_FUZZ=ON (clang; `make test-sanitize` and `make fuzz`)
# each target is a libFuzzer binary, build/.../fuzz/<target>_fuzz; otherwise it links
# fuzz_driver.cc and only replays inputs. Either way ctest replays, for each target, the seed
# corpus xins-fuzz-seeds writes from the recorded data and every regression input in
# regress/<target>/ (a crash found becomes a file there).
add_library(xins_fuzz_venue STATIC fuzz_venue.cc)
target_include_directories(xins_fuzz_venue PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(xins_fuzz_venue PUBLIC xins_server xins_client)
target_compile_definitions(xins_fuzz_venue PRIVATE XINS_SHARED_DIR="${XINS_SHARED_DIR}")

set(_fuzz_out ${CMAKE_BINARY_DIR}/fuzz)
add_executable(xins-fuzz-seeds fuzz_seeds.cc)
target_link_libraries(xins-fuzz-seeds PRIVATE xins_fuzz_venue)
target_compile_definitions(xins-fuzz-seeds PRIVATE XINS_SHARED_DIR="${XINS_SHARED_DIR}")
set_target_properties(xins-fuzz-seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${_fuzz_out})
add_test(NAME fuzz_seeds COMMAND xins-fuzz-seeds ${_fuzz_out}/seeds)
set_tests_properties(fuzz_seeds PROPERTIES FIXTURES_SETUP fuzz_seeds)

set(XINS_FUZZ_TARGETS trace_reader geojson_import session admin_upload http
    CACHE INTERNAL "fuzz targets")
foreach(target ${XINS_FUZZ_TARGETS})
  set(bin ${target}_fuzz)
  if(XINS_FUZZ)
    add_executable(${bin} ${target}_fuzz.cc)
    target_link_options(${bin} PRIVATE -fsanitize=fuzzer)
    # libFuzzer replays files and directories given with -runs=0.
    set(replay_args -runs=0)
  else()
    add_executable(${bin} ${target}_fuzz.cc fuzz_driver.cc)
    set(replay_args)
  endif()
  target_link_libraries(${bin} PRIVATE xins_fuzz_venue)
  set_target_properties(${bin} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${_fuzz_out})
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/regress/${target})
  add_test(NAME ${target}_fuzz_replay
           COMMAND ${bin} ${replay_args} ${_fuzz_out}/seeds/${target}
                   ${CMAKE_CURRENT_SOURCE_DIR}/regress/${target})
  set_tests_properties(${target}_fuzz_replay PROPERTIES FIXTURES_REQUIRED fuzz_seeds)
endforeach()
