# xins_server: gRPC services (thin adapters), HTTP (Boost.Beast), metrics, auth; xinsd main.
add_library(xins_server STATIC
  src/admin_core.cc
  src/admin_service.cc
  src/auth.cc
  src/checkpoints.cc
  src/convert.cc
  src/http_server.cc
  src/http_routes.cc
  src/http_sessions.cc
  src/locator_core.cc
  src/locator_service.cc
  src/json.cc
  src/log.cc
  src/map_sync.cc
  src/metrics.cc
  src/options.cc
  src/peer_limits.cc
  src/recorder.cc
  src/route_planner.cc
  src/redis.cc
  src/server.cc
  src/session_guide.cc
  src/session_queue.cc
  src/session_registry.cc
  src/status.cc
  ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cc
)
# The web viewer's files, embedded in the binary (src/web/assets.h).
set(XINS_WEB_FILES ${CMAKE_CURRENT_SOURCE_DIR}/src/web/index.html
                   ${CMAKE_CURRENT_SOURCE_DIR}/src/web/viewer.js
                   ${CMAKE_CURRENT_SOURCE_DIR}/src/web/viewer.css)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cc
  COMMAND ${CMAKE_COMMAND} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/web_assets.cc
          -DSRC_DIR=${CMAKE_CURRENT_SOURCE_DIR}/src/web -P ${CMAKE_CURRENT_SOURCE_DIR}/src/web/embed.cmake
  DEPENDS ${XINS_WEB_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/src/web/embed.cmake
  COMMENT "Embedding the web viewer")
target_include_directories(xins_server PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(xins_server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(xins_server
  PUBLIC xins_proto xins_mapstore xins_engine gRPC::grpc++ gRPC::grpc++_reflection
         absl::status absl::statusor absl::strings Boost::headers Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json OpenSSL::SSL OpenSSL::Crypto CLI11::CLI11
          PkgConfig::HIREDIS)
target_compile_definitions(xins_server PRIVATE XINS_VERSION="${PROJECT_VERSION}")

add_executable(xinsd src/xinsd_main.cc)
target_link_libraries(xinsd PRIVATE xins_server)
