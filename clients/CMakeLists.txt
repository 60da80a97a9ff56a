# Clients: the client library, the simulator and the tools. Clients may use proto, gRPC and the
# engine; the simulator library uses the engine only.

# xins_client_lib(NAME SOURCES...): a static library with the clients' public headers.
macro(xins_client_lib name)
  add_library(${name} STATIC ${ARGN})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
endmacro()

# xins_sim: the simulator (synthetic venue, walker, sensors, ILC 2.0 writer). Pure C++.
file(GLOB XINS_SIM_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sim/*.cc)
xins_client_lib(xins_sim ${XINS_SIM_SRCS})
target_link_libraries(xins_sim PUBLIC xins_engine)

# xins_client: typed stubs, reconnect-and-resume, the ILC 2.0 trace reader.
file(GLOB XINS_CLIENT_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
xins_client_lib(xins_client ${XINS_CLIENT_SRCS})
target_link_libraries(xins_client PUBLIC xins_proto xins_engine gRPC::grpc++
                      ZLIB::ZLIB absl::status absl::statusor absl::strings nlohmann_json::nlohmann_json
                      CLI11::CLI11)

# xins_sim_experiment: the paper's localisation experiment in simulation, in-process (the
# simulator's venue published through the map store's snapshot builders, SessionEngine runs).
add_library(xins_sim_experiment STATIC ${CMAKE_CURRENT_SOURCE_DIR}/experiment/sim_experiment.cc)
target_include_directories(xins_sim_experiment PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(xins_sim_experiment PUBLIC xins_client xins_sim xins_mapstore)

# Tools: clients/tools/foo_bar.cc becomes build/bin/xins-foo-bar.
file(GLOB XINS_TOOLS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*.cc)
foreach(tool ${XINS_TOOLS})
  get_filename_component(name ${tool} NAME_WE)
  string(REPLACE "_" "-" name "xins-${name}")
  add_executable(${name} ${tool})
  target_link_libraries(${name} PRIVATE xins_client xins_sim)
endforeach()
target_link_libraries(xins-sim-experiment PRIVATE xins_sim_experiment)
