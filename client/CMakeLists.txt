file(GLOB SRD_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(srd ${SRD_CLIENT_SOURCES})
target_link_libraries(srd PRIVATE srd_core nlohmann_json::nlohmann_json)
# The default --data of srd eval: the SHREC'07 data read in place (never copied).
target_compile_definitions(srd PRIVATE SRD_DATA_DIR="${SRD_DATA_DIR}")
