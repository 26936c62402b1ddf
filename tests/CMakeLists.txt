find_package(GTest REQUIRED)
include(GoogleTest)

# One executable per concept (tests/<concept>_test.cpp), discovered by ctest.
file(GLOB SRD_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
# A test's time limit: 600 s, three times that in a sanitizer tree, where the router's 40-shape
# comparisons alone took 600 s under ASan (docs/hardening.md) and the limit, not a report, failed them.
# SRD_TEST_SANITIZED tells a test that every call is slower (the soak's work floors).
if(SRD_SANITIZE)
  set(srd_test_timeout 1800)
  set(srd_test_sanitized SRD_TEST_SANITIZED=1)
else()
  set(srd_test_timeout 600)
  set(srd_test_sanitized "")
endif()
foreach(src ${SRD_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE srd_core GTest::gtest_main srd_allocator)
  if(name MATCHES "^(evaluation|exact_geodesic|icd|klf11)_test$")  # the evaluation (client/eval/)
    target_link_libraries(${name} PRIVATE srd_eval)
  endif()
  if(name MATCHES "^(server|shape_service|viewer)_")  # the service's tests link the server library (gRPC, RocksDB)
    target_link_libraries(${name} PRIVATE srd_server)
    add_dependencies(${name} srd srd-server)  # and run the real binaries
  endif()
  target_compile_definitions(${name} PRIVATE
    SRD_DATA_DIR="${SRD_DATA_DIR}" SRD_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    SRD_BINARY_DIR="${CMAKE_BINARY_DIR}" ${srd_test_sanitized})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${srd_test_timeout})
endforeach()

if(SRD_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB SRD_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
  list(FILTER SRD_BENCH_SOURCES EXCLUDE REGEX "/scale_bench\\.cpp$")  # its own main, below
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

# The TSan tree only: the check that its report filter (cmake/tsan_report_filter.cpp) and
# .ci/tsan.supp still let a race in srd's code be reported (tests/tsan_gate.cpp runs itself as the
# child it checks; its own main).
if(SRD_SANITIZE MATCHES "thread")
  add_executable(tsan_gate_test tsan_gate.cpp)
  target_link_libraries(tsan_gate_test PRIVATE srd_core srd_server GTest::gtest srd_allocator)
  target_compile_definitions(tsan_gate_test PRIVATE SRD_BINARY_DIR="${CMAKE_BINARY_DIR}"
                             SRD_TSAN_SUPPRESSIONS="${CMAKE_SOURCE_DIR}/.ci/tsan.supp")
  gtest_discover_tests(tsan_gate_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()

# The router's tests run the real srd-router beside the shards.
if(TARGET server_router_test)
  target_link_libraries(server_router_test PRIVATE srd_router)
  add_dependencies(server_router_test srd-router)
endif()

# The Kubernetes manifests rendered by kubectl's kustomize and their objects checked (skipped,
# exit 77, where kubectl is absent: it is no Debian 12 package; Debian's python3-yaml reads them).
add_test(NAME deploy.k8s_manifests
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/deploy/check_k8s.py ${CMAKE_SOURCE_DIR}/deploy/k8s)
set_tests_properties(deploy.k8s_manifests PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
# The rebalance tests run srd-router and `srd rebalance` beside the shards and place ids as they do.
if(TARGET server_rebalance_test)
  target_link_libraries(server_rebalance_test PRIVATE srd_placement)
  add_dependencies(server_rebalance_test srd-router)
endif()
if(TARGET server_router_bench)  # it runs the real binaries too
  target_compile_definitions(server_router_bench PRIVATE SRD_BINARY_DIR="${CMAKE_BINARY_DIR}")
  add_dependencies(server_router_bench srd-server srd-router)
endif()

# The image end to end with podman: opt-in (SRD_PODMAN_TEST=1) because it builds the whole project
# inside the image; skipped (77) otherwise or without podman.
add_test(NAME deploy.podman_cluster COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/podman_test.sh)
set_tests_properties(deploy.podman_cluster PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 5400
                     ENVIRONMENT "SRD_DATA_DIR=${SRD_DATA_DIR}")

# The tutorial cannot rot: every sh block of docs/getting-started.md runs against this build.
add_test(NAME Docs.GettingStarted COMMAND bash ${CMAKE_SOURCE_DIR}/docs/run_tutorial.sh ${CMAKE_BINARY_DIR})
set_tests_properties(Docs.GettingStarted PROPERTIES TIMEOUT 600)

# build/tests/scale_bench --shapes N [--json]: srd-server at N stored shapes (docs/scale.md). Not
# in ctest: a measurement, minutes long at 100k shapes.
add_executable(scale_bench scale_bench.cpp)
target_link_libraries(scale_bench PRIVATE srd_server srd_allocator)
target_compile_definitions(scale_bench PRIVATE SRD_DATA_DIR="${SRD_DATA_DIR}" SRD_BINARY_DIR="${CMAKE_BINARY_DIR}")
add_dependencies(scale_bench srd-server)
