// SPDX-License-Identifier: Apache-2.0
// IPv4 allowlists: which peer may connect, and whether it may write.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/result.hpp"

namespace labelpose::protocol {

/// One IPv4 address or CIDR block, host byte order.
struct Ipv4Block {
  std::uint32_t network = 0;
  std::uint32_t mask = 0;  ///< 0xFFFFFFFF for a single address
  [[nodiscard]] bool contains(std::uint32_t address) const { return (address & mask) == network; }
};

/// "192.168.0.10" or "10.0.0.0/8"; an error names the text (bits outside the mask are refused so
/// a typo such as 10.0.0.5/8 does not silently open the whole network).
Result<Ipv4Block> parse_ipv4_block(std::string_view text);

/// What a connecting peer may do.
enum class ClientAccess { kRefused, kReadOnly, kReadWrite };

/// The `allow` / `readonly_allow` decision: a peer in readonly_allow is read-only (even if also
/// in allow); otherwise a peer in allow, or any peer when allow is empty, is read-write.
class ClientPolicy {
 public:
  static Result<ClientPolicy> make(const std::vector<std::string>& allow,
                                   const std::vector<std::string>& readonly_allow);
  [[nodiscard]] ClientAccess classify(std::uint32_t address_host_order) const;
  /// A peer no list can name (a native IPv6 client of a "::" listener; the lists are IPv4):
  /// read-write when `allow` is empty (any address may connect), else refused.
  [[nodiscard]] ClientAccess classify_unlisted() const {
    return allow_.empty() ? ClientAccess::kReadWrite : ClientAccess::kRefused;
  }

 private:
  std::vector<Ipv4Block> allow_;
  std::vector<Ipv4Block> readonly_;
};

/// Dotted quad to host byte order; false when it is not one.
bool parse_ipv4(std::string_view text, std::uint32_t& address_host_order);

}  // namespace labelpose::protocol
