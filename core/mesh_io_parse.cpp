#include "core/mesh_io_parse.hpp"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <string>
#include <system_error>

namespace srd::internal {

std::string quote_token(std::string_view token) {
  constexpr size_t kMaxShown = 40;
  std::string out = "'";
  for (size_t i = 0; i < token.size() && i < kMaxShown; ++i) {
    const auto c = static_cast<unsigned char>(token[i]);
    out += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (token.size() > kMaxShown) out += "...";
  return out + "'";
}

bool parse_double(std::string_view token, double& value) {
  if (token.size() > 1 && token[0] == '+' && token[1] != '-') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, value);
  if (ptr != end) return false;
  if (ec == std::errc::result_out_of_range) {
    // from_chars leaves the value untouched on overflow and underflow; strtod gives ±inf
    // (then rejected as non-finite by the caller) or the denormal/zero the text means.
    value = std::strtod(std::string(token).c_str(), nullptr);
    return true;
  }
  return ec == std::errc();
}

bool parse_integer(std::string_view token, long long& value) {
  if (token.size() > 1 && token[0] == '+' && token[1] != '-') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, value);
  return ec == std::errc() && ptr == end;
}

bool all_finite(const double (&xyz)[3]) {
  return std::isfinite(xyz[0]) && std::isfinite(xyz[1]) && std::isfinite(xyz[2]);
}

long long parse_count(std::string_view token, const char* what, const Where& where, int line) {
  long long count = 0;
  if (!parse_integer(token, count)) where.fail(line, std::string("bad ") + what + " " + quote_token(token));
  if (count < 0) where.fail(line, std::string("negative ") + what + " " + str(count));
  if (count > kMaxCount) where.fail(line, std::string(what) + " " + str(count) + " is too large");
  return count;
}

void parse_xyz(Tokens& tokens, long long vertex, const Where& where, int line, double (&xyz)[3]) {
  std::string_view token;
  for (int k = 0; k < 3; ++k) {
    if (!tokens.next(token))
      where.fail(line, "vertex " + str(vertex) + " has " + str(k) + " coordinates, needs 3");
    if (!parse_double(token, xyz[k]))
      where.fail(line, "vertex " + str(vertex) + ": bad coordinate " + quote_token(token));
  }
  if (!all_finite(xyz)) where.fail(line, "vertex " + str(vertex) + " has a non-finite coordinate");
}

}  // namespace srd::internal
