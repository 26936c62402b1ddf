find_package(GTest REQUIRED)
include(GoogleTest)

# One executable per concept (tests/<concept>_test.cpp), discovered by ctest.
file(GLOB SRD_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${SRD_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE srd_core srd_exact_geodesic GTest::gtest_main srd_allocator)
  if(name MATCHES "^(server|shape_service)_")  # the service's tests link the server library (gRPC, RocksDB)
    target_link_libraries(${name} PRIVATE srd_server)
    add_dependencies(${name} srd srd-server)  # and run the real binaries
  endif()
  target_compile_definitions(${name} PRIVATE
    SRD_DATA_DIR="${SRD_DATA_DIR}" SRD_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    SRD_BINARY_DIR="${CMAKE_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()

if(SRD_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB SRD_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
  foreach(src ${SRD_BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE srd_core benchmark::benchmark srd_allocator)
    if(name MATCHES "^server_")
      target_link_libraries(${name} PRIVATE srd_server)
    endif()
    target_compile_definitions(${name} PRIVATE SRD_DATA_DIR="${SRD_DATA_DIR}")
  endforeach()
endif()
