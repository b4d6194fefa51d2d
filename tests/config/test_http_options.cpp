// SPDX-License-Identifier: Apache-2.0
// The `http:` section (status page and metrics): defaults, values, errors at their line.
#include <catch2/catch.hpp>
#include <cstdio>
#include <fstream>

#include "config/daemon_config.hpp"
#include "config_error.hpp"

using labelpose::config::load_config;
using labelpose::config::parse_config;
using labelpose::test::config_error_of;

namespace {

const char* kBase = "calibration: data/sample/calib.yaml\n";

}  // namespace

TEST_CASE("http: defaults are on, loopback only, port 8080, no trigger button", "[config]") {
  const auto r = parse_config(kBase, "labelposed.yaml");
  REQUIRE(r.ok());
  CHECK(r->http.enabled);
  CHECK(r->http.listen == "127.0.0.1");
  CHECK(r->http.port == 8080);
  CHECK_FALSE(r->http.allow_trigger);
  CHECK(r->http.threads == 4);
}

TEST_CASE("http: every key is read", "[config]") {
  const auto r = parse_config(std::string(kBase) +
                                  "http:\n"
                                  "  enabled: false\n"
                                  "  listen: 0.0.0.0\n"
                                  "  port: 8181\n"
                                  "  allow_trigger: true\n"
                                  "  threads: 2\n",
                              "labelposed.yaml");
  REQUIRE(r.ok());
  CHECK_FALSE(r->http.enabled);
  CHECK(r->http.listen == "0.0.0.0");
  CHECK(r->http.port == 8181);
  CHECK(r->http.allow_trigger);
  CHECK(r->http.threads == 2);
}

TEST_CASE("http: bad values and unknown keys name file, line, column and key", "[config]") {
  CHECK(config_error_of(std::string(kBase) + "http:\n  port: 70000\n") ==
        "labelposed.yaml:3:9: http.port: expected an integer in [0, 65535], got \"70000\"");
  CHECK(config_error_of(std::string(kBase) + "http:\n  allow_trigger: yes please\n")
            .rfind("labelposed.yaml:3:18: http.allow_trigger: ", 0) == 0);
  const std::string unknown = config_error_of(std::string(kBase) + "http:\n  allow_triger: true\n");
  CHECK(unknown.rfind("labelposed.yaml:3:3: http.allow_triger: unknown key", 0) == 0);
  CHECK(config_error_of(std::string(kBase) + "http:\n  listen: \"\"\n").find("http.listen") !=
        std::string::npos);
}

TEST_CASE("load_config keeps the file's text for the status page", "[config]") {
  const std::string path = "/tmp/labelpose-http-options-test.yaml";
  const std::string text = std::string(kBase) + "# a comment the technician wrote\n";
  { std::ofstream(path) << text; }
  const auto r = load_config(path);
  std::remove(path.c_str());
  REQUIRE(r.ok());
  CHECK(r->source_text == text);
}
