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
target_link_libraries(srd_auth PUBLIC srd_core gRPC::grpc++ OpenSSL::Crypto)
add_library(srd_server STATIC
  status.cpp shape_store.cpp request_stats.cpp feature_pool.cpp shape_index.cpp
  request_validation.cpp shape_service.cpp shape_service_retrieve.cpp callback_service.cpp server.cpp)
target_include_directories(srd_server PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(srd_server PUBLIC srd_core srd_convert srd_proto srd_auth gRPC::grpc++ gRPC::grpc++_reflection
                      RocksDB::rocksdb-shared TBB::tbb)
add_executable(srd-server main.cpp)
target_link_libraries(srd-server PRIVATE srd_server srd_allocator)
# srd-router: the same service over several srd-server shards (server/router.hpp); it links no
# numerics beyond core's errors, and no RocksDB. Its listening side is srd_auth's, its channels to
# the shards the CLI's (client/channel.cpp).
add_library(srd_router STATIC router.cpp ${CMAKE_SOURCE_DIR}/client/channel.cpp)
target_include_directories(srd_router PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(srd_router PUBLIC srd_core srd_proto srd_auth gRPC::grpc++ gRPC::grpc++_reflection)
add_executable(srd-router router_main.cpp)
target_link_libraries(srd-router PRIVATE srd_router srd_allocator)
