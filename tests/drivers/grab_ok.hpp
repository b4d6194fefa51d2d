// SPDX-License-Identifier: Apache-2.0
// The drivers tests' grab: a pair, or the test fails with the driver's error code and message.
#pragma once

#include <catch2/catch.hpp>
#include <chrono>
#include <variant>

#include "drivers/stereo_source.hpp"

namespace labelpose::test {

inline drivers::StereoFrame grab_ok(drivers::StereoSource& source,
                                    std::chrono::milliseconds timeout = std::chrono::seconds(3)) {
  auto r = source.grab(timeout);
  if (auto* e = std::get_if<drivers::GrabError>(&r)) {
    FAIL("grab failed (" << drivers::to_string(e->code) << "): " << e->message);
  }
  return std::get<drivers::StereoFrame>(r);
}

}  // namespace labelpose::test
