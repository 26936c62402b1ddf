#pragma once
// Where a shape lives in a cluster of srd-server shards (docs/deploy.md): rendezvous
// (highest-random-weight) hashing of the shape id over the shard names as given. srd-router
// places every call with it, and `srd rebalance` moves the ids whose owner changes with it; a
// small library of its own (srd_placement) so that the CLI links this and nothing of the router.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace srd::server {

// The stable 64-bit placement hash: FNV-1a 64 over the shard name, one 0xff byte (never in a
// valid id or address) and the id, then the splitmix64 finaliser for avalanche (FNV-1a alone
// mixes its last bytes poorly, which biases rendezvous hashing). Fixed forever: changing it
// moves every shape.
uint64_t placement_hash(std::string_view shard, std::string_view id);

// The owner of `id`: the shard with the highest placement_hash (the first on a tie).
int owner_of(const std::vector<std::string>& shards, std::string_view id);

}  // namespace srd::server
