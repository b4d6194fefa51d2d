// SPDX-License-Identifier: Apache-2.0
// ModbusOptions::validate.
#include "protocol/modbus_options.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>

#include <cstdint>

#include "protocol/ip_allowlist.hpp"

namespace labelpose::protocol {

Status ModbusOptions::validate() const {
  in6_addr address6{};
  std::uint32_t address = 0;
  if (!parse_ipv4(listen, address) && inet_pton(AF_INET6, listen.c_str(), &address6) != 1)
    return Status::Fail(
        "modbus.listen must be an IPv4 or IPv6 address such as 0.0.0.0 or :: (every interface), "
        "not '" +
        listen + "'");
  if (port < 0 || port > 65535)
    return Status::Fail("modbus.port must be 0..65535, not " + std::to_string(port));
  if (max_clients < 1 || max_clients > 1000)
    return Status::Fail("modbus.max_clients must be 1..1000, not " + std::to_string(max_clients));
  if (idle_timeout_s < 0)
    return Status::Fail("modbus.idle_timeout_s must be >= 0 (0 = never), not " +
                        std::to_string(idle_timeout_s));
  if (unit_id < 0 || unit_id > 255)
    return Status::Fail("modbus.unit_id must be 0..255 (0 = any), not " + std::to_string(unit_id));
  if (word_order != WordOrder::kBig && word_order != WordOrder::kLittle)
    return Status::Fail("modbus.word_order must be big or little");
  auto policy = ClientPolicy::make(allow, readonly_allow);
  if (!policy) return Status::Fail(policy.error());
  return Status::Ok();
}

}  // namespace labelpose::protocol
