# srd_proto: messages and service stubs generated into the build tree (docs/design.md §7: generated code goes
# to the build tree only).
set(SRD_PROTO_FILES ${CMAKE_CURRENT_SOURCE_DIR}/srd/v1/srd.proto
                    ${CMAKE_CURRENT_SOURCE_DIR}/grpc/health/v1/health.proto)
set(SRD_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${SRD_PROTO_OUT})
set(SRD_PROTO_SOURCES)
foreach(proto ${SRD_PROTO_FILES})
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${proto})
  string(REGEX REPLACE "\\.proto$" "" stem ${rel})
  set(outs ${SRD_PROTO_OUT}/${stem}.pb.cc ${SRD_PROTO_OUT}/${stem}.pb.h
           ${SRD_PROTO_OUT}/${stem}.grpc.pb.cc ${SRD_PROTO_OUT}/${stem}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outs}
    COMMAND protobuf::protoc
    ARGS --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --cpp_out=${SRD_PROTO_OUT} --grpc_out=${SRD_PROTO_OUT}
         --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin> ${proto}
    DEPENDS ${proto} protobuf::protoc gRPC::grpc_cpp_plugin
    COMMENT "protoc ${rel}")
  list(APPEND SRD_PROTO_SOURCES ${outs})
endforeach()
add_library(srd_proto STATIC ${SRD_PROTO_SOURCES})
target_include_directories(srd_proto PUBLIC ${SRD_PROTO_OUT})
target_link_libraries(srd_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# Generated code is not ours to warn about.
target_compile_options(srd_proto PRIVATE -w)
