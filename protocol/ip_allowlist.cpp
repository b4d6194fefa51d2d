// SPDX-License-Identifier: Apache-2.0
// IPv4 allowlist parsing and matching.
#include "protocol/ip_allowlist.hpp"

#include <arpa/inet.h>

#include <charconv>

namespace labelpose::protocol {

bool parse_ipv4(std::string_view text, std::uint32_t& address_host_order) {
  const std::string copy(text);
  in_addr addr{};
  // inet_pton accepts only the strict dotted quad, unlike inet_aton ("10.1" would be 10.0.0.1).
  if (inet_pton(AF_INET, copy.c_str(), &addr) != 1) return false;
  address_host_order = ntohl(addr.s_addr);
  return true;
}

Result<Ipv4Block> parse_ipv4_block(std::string_view text) {
  const auto slash = text.find('/');
  std::uint32_t address = 0;
  if (!parse_ipv4(text.substr(0, slash), address))
    return Error{"'" + std::string(text) + "' is not an IPv4 address or CIDR block"};
  int bits = 32;
  if (slash != std::string_view::npos) {
    const auto digits = text.substr(slash + 1);
    const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), bits);
    if (ec != std::errc() || end != digits.data() + digits.size() || bits < 0 || bits > 32)
      return Error{"'" + std::string(text) + "': prefix length must be 0..32"};
  }
  const std::uint32_t mask = bits == 0 ? 0u : ~std::uint32_t{0} << (32 - bits);
  if ((address & ~mask) != 0)
    return Error{"'" + std::string(text) + "' has host bits set outside its /" +
                 std::to_string(bits) + " prefix"};
  return Ipv4Block{address, mask};
}

Result<ClientPolicy> ClientPolicy::make(const std::vector<std::string>& allow,
                                        const std::vector<std::string>& readonly_allow) {
  ClientPolicy policy;
  for (std::size_t i = 0; i < allow.size(); ++i) {
    auto block = parse_ipv4_block(allow[i]);
    if (!block) return Error{"modbus.allow[" + std::to_string(i) + "]: " + block.error()};
    policy.allow_.push_back(*block);
  }
  for (std::size_t i = 0; i < readonly_allow.size(); ++i) {
    auto block = parse_ipv4_block(readonly_allow[i]);
    if (!block) return Error{"modbus.readonly_allow[" + std::to_string(i) + "]: " + block.error()};
    policy.readonly_.push_back(*block);
  }
  return policy;
}

ClientAccess ClientPolicy::classify(std::uint32_t address_host_order) const {
  for (const auto& b : readonly_)
    if (b.contains(address_host_order)) return ClientAccess::kReadOnly;
  if (allow_.empty()) return ClientAccess::kReadWrite;
  for (const auto& b : allow_)
    if (b.contains(address_host_order)) return ClientAccess::kReadWrite;
  return ClientAccess::kRefused;
}

}  // namespace labelpose::protocol
