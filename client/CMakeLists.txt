# srd_exact_geodesic: the evaluation's exact polyhedral geodesics (CGAL, header-only), kept out of
# srd_core so that core stays CGAL-free.
find_package(CGAL REQUIRED)
add_library(srd_exact_geodesic STATIC exact_geodesic.cpp)
target_link_libraries(srd_exact_geodesic PUBLIC srd_core CGAL::CGAL)

file(GLOB SRD_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM SRD_CLIENT_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/exact_geodesic.cpp)
add_executable(srd ${SRD_CLIENT_SOURCES})
target_link_libraries(srd PRIVATE srd_core srd_convert srd_proto gRPC::grpc++ srd_exact_geodesic nlohmann_json::nlohmann_json srd_allocator)
# The default --data of srd eval: the SHREC'07 data read in place (never copied).
target_compile_definitions(srd PRIVATE SRD_DATA_DIR="${SRD_DATA_DIR}")
