# libFuzzer targets (issue 19; SRD_FUZZ=ON, clang): the whole tree is compiled with
# -fsanitize=fuzzer-no-link,address,undefined (top CMakeLists.txt); each target links libFuzzer.
# .ci/fuzz builds them, makes the seed corpora with fuzz_seeds and runs each target.

# The three mesh readers: one source, the format fixed at compile time.
foreach(format off obj ply)
  add_executable(fuzz_mesh_${format} mesh_reader_fuzz.cpp)
  target_compile_definitions(fuzz_mesh_${format} PRIVATE SRD_FUZZ_FORMAT=${format})
  target_link_libraries(fuzz_mesh_${format} PRIVATE srd_core)
  target_link_options(fuzz_mesh_${format} PRIVATE -fsanitize=fuzzer)
endforeach()

# ShapeRecord bytes -> ShapeFeatures -> a match against a valid shape.
add_executable(fuzz_features features_fuzz.cpp)
target_link_libraries(fuzz_features PRIVATE srd_core srd_convert)
target_link_options(fuzz_features PRIVATE -fsanitize=fuzzer)

# Ingest / Match / Retrieve requests against an in-process srd-server.
add_executable(fuzz_requests requests_fuzz.cpp)
target_include_directories(fuzz_requests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(fuzz_requests PRIVATE srd_server)
target_link_options(fuzz_requests PRIVATE -fsanitize=fuzzer)

# The seed corpora, written at run time (never committed): generated shapes, SHREC'07 pieces.
add_executable(fuzz_seeds make_seeds.cpp)
target_link_libraries(fuzz_seeds PRIVATE srd_core srd_convert)

set(SRD_FUZZ_TARGETS fuzz_mesh_off fuzz_mesh_obj fuzz_mesh_ply fuzz_features fuzz_requests PARENT_SCOPE)
