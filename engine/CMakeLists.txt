# xins_engine: the XINS algorithms. Pure C++; links Eigen and nothing else (docs/design.md
# dependency rule). No I/O, no threads, no clocks, no global RNG.
file(GLOB_RECURSE XINS_ENGINE_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(xins_engine STATIC ${XINS_ENGINE_SRCS})
target_include_directories(xins_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(xins_engine PUBLIC Eigen3::Eigen)
# The filter's propagation loop (compiled to vectorise) and the WiFi terms' batch loop: -O3, no
# FMA contraction, the same bits in every clone (src/fusion/step_kernel.h, src/x/wifi_terms.h).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/fusion/step_kernel.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/src/x/wifi_terms.cc
  PROPERTIES COMPILE_OPTIONS "-O3;-ffp-contract=off")
