# xins_client: client library (typed stubs, the ILC trace reader) and the tools
# xins-replay, xins-survey, xins-calib, xins-sim. Clients may use proto, gRPC and the engine.
file(GLOB XINS_CLIENT_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
if(XINS_CLIENT_SRCS)
  add_library(xins_client STATIC ${XINS_CLIENT_SRCS})
  target_include_directories(xins_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(xins_client PUBLIC xins_proto xins_engine gRPC::grpc++ ZLIB::ZLIB
                        absl::status absl::statusor absl::strings)
endif()

add_executable(xins-admin tools/xins_admin.cc)
target_link_libraries(xins-admin PRIVATE xins_proto gRPC::grpc++ absl::status)
