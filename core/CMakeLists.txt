# srd_core: pure numerics. Eigen, CHOLMOD, Spectra, TBB — no gRPC, no RocksDB, no files but meshes.
file(GLOB SRD_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(srd_core STATIC ${SRD_CORE_SOURCES})
target_include_directories(srd_core PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(srd_core PUBLIC Eigen3::Eigen CHOLMOD::CHOLMOD TBB::tbb)
# A TSan tree: TBB on the calling thread only, and the filter of reports wholly inside gRPC, protobuf
# and abseil, in every program linking srd_core (each file says why).
if(SRD_SANITIZE MATCHES "thread")
  target_sources(srd_core INTERFACE ${CMAKE_SOURCE_DIR}/cmake/tsan_serial_tbb.cpp
                                    ${CMAKE_SOURCE_DIR}/cmake/tsan_report_filter.cpp)
endif()
