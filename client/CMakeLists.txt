# srd_eval (client/eval/): the evaluation, its data readers and its geodesics (CGAL).
add_subdirectory(eval)

file(GLOB SRD_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(srd ${SRD_CLIENT_SOURCES})
target_link_libraries(srd PRIVATE srd_core srd_eval srd_convert srd_placement srd_proto gRPC::grpc++ nlohmann_json::nlohmann_json srd_allocator)
# The default --data of srd eval: the SHREC'07 data read in place (never copied).
target_compile_definitions(srd PRIVATE SRD_DATA_DIR="${SRD_DATA_DIR}")
