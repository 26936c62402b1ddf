# srd_convert: the core <-> srd.v1 conversions, shared by the server and the CLI's Match requests;
# srd_server: the store, the service logic (ShapeService), the gRPC service over it and the
# Server; srd-server: its main.
add_library(srd_convert STATIC convert.cpp)
target_include_directories(srd_convert PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(srd_convert PUBLIC srd_core srd_proto)
find_package(OpenSSL REQUIRED)  # TLS key checks, SHA-256 and CRYPTO_memcmp of the tokens (server/auth)
# srd_auth: the listening side's TLS, tokens and listen rule (server/auth.hpp), for srd-server and srd-router.
add_library(srd_auth STATIC auth.cpp)
target_include_directories(srd_auth PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(srd_auth PUBLIC srd_core srd_proto gRPC::grpc++ OpenSSL::Crypto)
add_library(srd_server STATIC
  status.cpp shape_store.cpp request_stats.cpp feature_pool.cpp ann_index.cpp shape_index.cpp
  request_validation.cpp shape_service.cpp shape_service_retrieve.cpp shape_service_export.cpp callback_service.cpp server.cpp
  dense_distances.cpp)
target_include_directories(srd_server PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(srd_server PUBLIC srd_core srd_convert srd_proto srd_auth gRPC::grpc++ gRPC::grpc++_reflection
                      RocksDB::rocksdb-shared TBB::tbb OpenSSL::Crypto)
# The viewer (issue 20, docs/viewer.md): the JSON API over HTTP (cpp-httplib, Debian
# libcpp-httplib-dev) and the page, bundled at build time by viewer/bundle.sh (three.js from npm,
# or from SRD_VIEWER_VENDOR; esbuild) and embedded by viewer/embed.cmake.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
option(SRD_VIEWER "Embed the viewer's page in srd-server (npm's three.js at build time)" ON)
set(SRD_VIEWER_VENDOR "" CACHE PATH
    "A node_modules folder holding three at the locked version, used instead of npm (offline builds)")
set(SRD_VIEWER_PAGE_FILES index.html viewer.js viewer.css)
set(SRD_VIEWER_FILES ${SRD_VIEWER_PAGE_FILES})
if(SRD_VIEWER)
  set(bundle ${CMAKE_CURRENT_BINARY_DIR}/viewer)
  set(sources ${CMAKE_CURRENT_SOURCE_DIR}/viewer/package.json ${CMAKE_CURRENT_SOURCE_DIR}/viewer/package-lock.json
              ${CMAKE_CURRENT_SOURCE_DIR}/viewer/bundle.sh)
  foreach(f ${SRD_VIEWER_PAGE_FILES})
    list(APPEND sources ${CMAKE_CURRENT_SOURCE_DIR}/viewer/${f})
  endforeach()
  list(TRANSFORM SRD_VIEWER_FILES PREPEND ${bundle}/ OUTPUT_VARIABLE bundle_files)
  add_custom_command(OUTPUT ${bundle_files}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/viewer/bundle.sh ${CMAKE_CURRENT_SOURCE_DIR}/viewer ${bundle} "${SRD_VIEWER_VENDOR}"
    DEPENDS ${sources} COMMENT "Bundling the viewer (server/viewer/bundle.sh)" VERBATIM)
  set(assets_cpp ${CMAKE_CURRENT_BINARY_DIR}/viewer_assets.cpp)
  string(REPLACE ";" "|" files_arg "${SRD_VIEWER_FILES}")
  add_custom_command(OUTPUT ${assets_cpp}
    COMMAND ${CMAKE_COMMAND} -DBUNDLE=${bundle} -DOUT=${assets_cpp} -DFILES=${files_arg}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/viewer/embed.cmake
    DEPENDS ${bundle_files} ${CMAKE_CURRENT_SOURCE_DIR}/viewer/embed.cmake COMMENT "Embedding the viewer" VERBATIM)
  set_source_files_properties(${assets_cpp} PROPERTIES OBJECT_DEPENDS "${bundle_files}")
else()
  set(assets_cpp ${CMAKE_CURRENT_SOURCE_DIR}/viewer/empty_assets.cpp)
endif()
target_sources(srd_server PRIVATE http_api.cpp ${assets_cpp})
target_link_libraries(srd_server PUBLIC PkgConfig::HTTPLIB nlohmann_json::nlohmann_json)
add_executable(srd-server main.cpp)
target_link_libraries(srd-server PRIVATE srd_server srd_allocator)
# srd-router: the same service over several srd-server shards (server/router.hpp); it links no
# numerics beyond core's errors, and no RocksDB. Its listening side is srd_auth's, its channels to
# the shards the CLI's (client/channel.cpp).
# The placement (rendezvous hashing): the router's and srd rebalance's one copy.
add_library(srd_placement STATIC placement.cpp)
target_include_directories(srd_placement PUBLIC ${CMAKE_SOURCE_DIR})
add_library(srd_router STATIC router.cpp ${CMAKE_SOURCE_DIR}/client/channel.cpp)
target_include_directories(srd_router PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(srd_router PUBLIC srd_placement srd_core srd_convert srd_proto srd_auth gRPC::grpc++ gRPC::grpc++_reflection)
add_executable(srd-router router_main.cpp)
target_link_libraries(srd-router PRIVATE srd_router srd_allocator)
