# srd_core: pure numerics. Eigen, CHOLMOD, Spectra, TBB — no gRPC, no RocksDB, no files but meshes.
file(GLOB SRD_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(srd_core STATIC ${SRD_CORE_SOURCES})
target_include_directories(srd_core PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(srd_core PUBLIC Eigen3::Eigen CHOLMOD::CHOLMOD TBB::tbb)
