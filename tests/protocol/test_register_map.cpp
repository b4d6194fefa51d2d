// SPDX-License-Identifier: Apache-2.0
// Register encoding, options validation and the IPv4 allowlist.
#include <catch2/catch.hpp>
#include <cstring>

#include "protocol/ip_allowlist.hpp"
#include "protocol/modbus_options.hpp"
#include "protocol/register_map.hpp"

using namespace labelpose;
using namespace labelpose::protocol;

TEST_CASE("float32 and uint32 follow the configured word order", "[protocol]") {
  // 1.0f is 0x3F800000: big order puts the high word at the lower address.
  CHECK(encode_f32(1.0f, WordOrder::kBig) == std::array<std::uint16_t, 2>{0x3F80, 0x0000});
  CHECK(encode_f32(1.0f, WordOrder::kLittle) == std::array<std::uint16_t, 2>{0x0000, 0x3F80});
  CHECK(encode_u32(0x12345678u, WordOrder::kBig) == std::array<std::uint16_t, 2>{0x1234, 0x5678});
  CHECK(encode_u32(0x12345678u, WordOrder::kLittle) ==
        std::array<std::uint16_t, 2>{0x5678, 0x1234});
  for (const float v : {0.0f, -1.5f, 123.456f, -9876.5f, 1e-20f}) {
    for (const auto order : {WordOrder::kBig, WordOrder::kLittle}) {
      const auto w = encode_f32(v, order);
      CHECK(decode_f32(w.data(), order) == v);
    }
  }
  const auto w = encode_f32(-2.25f, WordOrder::kBig);
  CHECK(decode_f32(w.data(), WordOrder::kLittle) != -2.25f);
}

TEST_CASE("status names and word order names", "[protocol]") {
  CHECK(status_name(PlcStatus::kOk) == "OK");
  CHECK(status_name(PlcStatus::kBadIndex) == "BAD_INDEX");
  CHECK(status_name(std::uint16_t{42}) == "UNKNOWN");
  CHECK(parse_word_order("little") == WordOrder::kLittle);
  CHECK(parse_word_order("big") == WordOrder::kBig);
  CHECK_FALSE(parse_word_order("Big").has_value());
}

TEST_CASE("the register addresses are the ones the robot cell was promised", "[protocol]") {
  CHECK(reg::kCommand == 0);
  CHECK(reg::kRequestId == 2);
  CHECK(reg::kHeartbeat == 100);
  CHECK(reg::kDoneId == 102);
  CHECK(reg::kFrameSeq == 106);
  CHECK(reg::kResultBlock == 110);
  CHECK(reg::kEuler == 134);
  CHECK(reg::kScore == 140);
  CHECK(reg::kMatches == 142);
  CHECK(reg::kLongSide == 143);
  CHECK(reg::kShortSide == 145);
  CHECK(reg::kCapturedId == 147);
  CHECK(reg::kRecipe == 148);
}

TEST_CASE("ModbusOptions::validate names the offending key", "[protocol]") {
  ModbusOptions o;
  CHECK(o.validate().ok());
  o.port = 70000;
  REQUIRE_FALSE(o.validate().ok());
  CHECK(o.validate().error().find("modbus.port") != std::string::npos);
  o = {};
  o.listen = "localhost";
  REQUIRE_FALSE(o.validate().ok());
  CHECK(o.validate().error().find("modbus.listen") != std::string::npos);
  o = {};
  o.allow = {"10.0.0.1", "10.0.0.0/33"};
  REQUIRE_FALSE(o.validate().ok());
  CHECK(o.validate().error().find("modbus.allow[1]") != std::string::npos);
  o = {};
  o.readonly_allow = {"192.168.1.7/24"};  // host bits set: a likely typo
  REQUIRE_FALSE(o.validate().ok());
  CHECK(o.validate().error().find("modbus.readonly_allow[0]") != std::string::npos);
  o = {};
  o.max_clients = 0;
  CHECK(o.validate().error().find("modbus.max_clients") != std::string::npos);
  o = {};
  o.idle_timeout_s = -1;
  CHECK(o.validate().error().find("modbus.idle_timeout_s") != std::string::npos);
  o = {};
  o.unit_id = 256;
  CHECK(o.validate().error().find("modbus.unit_id") != std::string::npos);
}

TEST_CASE("allowlist: read-only entries win, empty allow admits everyone", "[protocol]") {
  std::uint32_t a = 0, b = 0, c = 0;
  REQUIRE(parse_ipv4("10.0.0.5", a));
  REQUIRE(parse_ipv4("10.0.1.5", b));
  REQUIRE(parse_ipv4("127.0.0.1", c));
  CHECK_FALSE(parse_ipv4("10.1", a));

  auto open = ClientPolicy::make({}, {});
  REQUIRE(open.ok());
  CHECK(open->classify(c) == ClientAccess::kReadWrite);

  auto policy = ClientPolicy::make({"10.0.0.0/24"}, {"10.0.1.5"});
  REQUIRE(policy.ok());
  CHECK(policy->classify(a) == ClientAccess::kReadWrite);
  CHECK(policy->classify(b) == ClientAccess::kReadOnly);
  CHECK(policy->classify(c) == ClientAccess::kRefused);

  auto hmi_only = ClientPolicy::make({}, {"127.0.0.1"});
  REQUIRE(hmi_only.ok());
  CHECK(hmi_only->classify(c) == ClientAccess::kReadOnly);
  CHECK(hmi_only->classify(a) == ClientAccess::kReadWrite);
}
