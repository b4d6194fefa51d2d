// SPDX-License-Identifier: Apache-2.0
// `modbus:` options: where the PLC server listens, who may connect, and how poses are encoded.
#pragma once

#include <string>
#include <vector>

#include "pipeline/result.hpp"
#include "pipeline/rotation_conventions.hpp"
#include "protocol/register_map.hpp"

namespace labelpose::protocol {

/// The PLC server's options. Each field is the YAML key of the same name under `modbus:`.
struct ModbusOptions {
  /// Address to bind: IPv4 (0.0.0.0 = every interface) or IPv6 (:: = every interface, IPv4
  /// clients included: the socket is dual-stack).
  std::string listen = "0.0.0.0";
  int port = 1502;  ///< TCP port; 0 = an ephemeral port (tests read bound_port())
  WordOrder word_order = WordOrder::kBig;  ///< `big` | `little`: 32-bit values' register order
  /// Registers 134..139: `kuka_abc` (default), `fanuc_wpr` or `rotation_vector` (radians, as
  /// the controller uses it). `quaternion` has four values: 134..139 then keep KUKA A B C and the
  /// quaternion is read at 150..157 (which is filled for every convention).
  RotationConvention rotation = RotationConvention::kKukaABC;
  /// Clients allowed to read and write: IPv4 addresses or CIDR blocks ("10.0.0.0/24").
  /// Empty = any address may connect. IPv4 clients of a "::" listener are judged by their IPv4
  /// address; native IPv6 clients are refused unless this is empty.
  std::vector<std::string> allow;
  /// Clients that may only read (HMIs, dashboards): their writes are refused with exception 01.
  /// An address listed here is accepted even when `allow` is non-empty and does not list it.
  std::vector<std::string> readonly_allow;
  int max_clients = 32;     ///< simultaneous connections; one more is accepted and closed at once
  int idle_timeout_s = 60;  ///< a connection silent this long is closed; 0 = never
  int unit_id = 0;          ///< Modbus unit id answered; 0 = any (TCP servers usually ignore it)

  /// Ok, or a message naming the offending key (`modbus.port must be 0..65535, not 70000`).
  [[nodiscard]] Status validate() const;
};

}  // namespace labelpose::protocol
