file(GLOB SRD_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(srd ${SRD_CLIENT_SOURCES})
target_link_libraries(srd PRIVATE srd_core srd_proto gRPC::grpc++ nlohmann_json::nlohmann_json)
