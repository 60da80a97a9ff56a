# xins_mapstore: the SQLite map store. Depends on the engine, SQLite and Abseil (status types);
# never on protobuf or gRPC.
file(GLOB_RECURSE XINS_MAPSTORE_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(xins_mapstore STATIC ${XINS_MAPSTORE_SRCS})
target_include_directories(xins_mapstore PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(xins_mapstore PUBLIC xins_engine SQLite::SQLite3 absl::status absl::statusor absl::strings
                      nlohmann_json::nlohmann_json)
