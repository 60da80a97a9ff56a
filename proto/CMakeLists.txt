# xins_proto: C++ messages and gRPC stubs generated from proto/xins/v1/*.proto.
set(XINS_PROTOS
  ${CMAKE_CURRENT_SOURCE_DIR}/xins/v1/common.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/xins/v1/locator.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/xins/v1/admin.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/xins/v1/checkpoint.proto
)
set(XINS_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${XINS_PROTO_OUT})
set(XINS_PROTO_SRCS)
foreach(proto ${XINS_PROTOS})
  get_filename_component(name ${proto} NAME_WE)
  set(base ${XINS_PROTO_OUT}/xins/v1/${name})
  list(APPEND XINS_PROTO_SRCS ${base}.pb.cc ${base}.grpc.pb.cc)
  add_custom_command(
    OUTPUT ${base}.pb.cc ${base}.pb.h ${base}.grpc.pb.cc ${base}.grpc.pb.h
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${XINS_PROTO_OUT}
      --grpc_out=${XINS_PROTO_OUT}
      --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN}
      ${proto}
    DEPENDS ${proto} ${XINS_PROTOS}
    COMMENT "protoc ${name}.proto"
    VERBATIM)
endforeach()
add_library(xins_proto STATIC ${XINS_PROTO_SRCS})
target_include_directories(xins_proto PUBLIC ${XINS_PROTO_OUT})
target_link_libraries(xins_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_compile_options(xins_proto PRIVATE -w)
