#include "server/placement.hpp"

namespace srd::server {

uint64_t placement_hash(std::string_view shard, std::string_view id) {
  uint64_t h = 0xcbf29ce484222325ull;  // FNV-1a 64 offset basis
  auto add = [&](unsigned char c) {
    h ^= c;
    h *= 0x100000001b3ull;  // FNV-1a 64 prime
  };
  for (unsigned char c : shard) add(c);
  add(0xff);
  for (unsigned char c : id) add(c);
  h ^= h >> 30;  // splitmix64 finaliser
  h *= 0xbf58476d1ce4e5b9ull;
  h ^= h >> 27;
  h *= 0x94d049bb133111ebull;
  h ^= h >> 31;
  return h;
}

int owner_of(const std::vector<std::string>& shards, std::string_view id) {
  int best = 0;
  uint64_t best_hash = 0;
  for (int i = 0; i < static_cast<int>(shards.size()); ++i) {
    const uint64_t h = placement_hash(shards[i], id);
    if (i == 0 || h > best_hash) best = i, best_hash = h;
  }
  return best;
}

}  // namespace srd::server
