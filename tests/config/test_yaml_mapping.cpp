// SPDX-License-Identifier: Apache-2.0
// The field-table mapping itself, on small structs of the test's own: types, ranges, messages.
#include <catch2/catch.hpp>

#include "config/yaml_mapping.hpp"

namespace {

enum class Color { kRed, kGreen };

struct Inner {
  double max_rotation_deg = 30;
  int count = 3;
  labelpose::Status validate() const {
    if (count > 10 && max_rotation_deg > 45)
      return labelpose::Status::Fail("count and max_rotation_deg too large together");
    return labelpose::Status::Ok();
  }
};

struct Outer {
  std::string name = "default";
  bool enabled = false;
  Color color = Color::kRed;
  std::uint16_t port = 1502;
  std::vector<std::string> allow;
  std::map<std::string, std::string> features;
  Inner inner;
};

}  // namespace

namespace labelpose::config {
template <>
struct EnumNames<Color> {
  static constexpr std::pair<Color, const char*> names[] = {{Color::kRed, "red"},
                                                            {Color::kGreen, "green"}};
};
template <>
struct Mapping<Inner> {
  static const FieldTable<Inner>& fields() {
    static const FieldTable<Inner> t = {
        field("max_rotation_deg", &Inner::max_rotation_deg, open_closed(0, 90)),
        field("count", &Inner::count, at_least(1))};
    return t;
  }
};
template <>
struct Mapping<Outer> {
  static const FieldTable<Outer>& fields() {
    static const FieldTable<Outer> t = {
        field("name", &Outer::name),   field("enabled", &Outer::enabled),
        field("color", &Outer::color), field("port", &Outer::port, at_least(1)),
        field("allow", &Outer::allow), field("features", &Outer::features),
        field("inner", &Outer::inner)};
    return t;
  }
};
}  // namespace labelpose::config

namespace {

using labelpose::config::ConfigError;

Outer parse(const std::string& text) {
  Outer out;
  labelpose::config::decode(labelpose::config::Source{"t.yaml"}, YAML::Load(text), "", out);
  return out;
}

std::string mapping_error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST_CASE("mapping reads every supported type onto the struct", "[config]") {
  const Outer o = parse(
      "name: cell3\nenabled: true\ncolor: green\nport: 15020\nallow: [127.0.0.1, 10.0.0.2]\n"
      "features: {Gain: '3'}\ninner: {max_rotation_deg: 12.5, count: 7}\n");
  CHECK(o.name == "cell3");
  CHECK(o.enabled);
  CHECK(o.color == Color::kGreen);
  CHECK(o.port == 15020);
  CHECK(o.allow == std::vector<std::string>{"127.0.0.1", "10.0.0.2"});
  CHECK(o.features.at("Gain") == "3");
  CHECK(o.inner.max_rotation_deg == Approx(12.5));
  CHECK(o.inner.count == 7);
}

TEST_CASE("absent keys keep their defaults", "[config]") {
  const Outer o = parse("inner: {count: 4}\n");
  CHECK(o.name == "default");
  CHECK(o.port == 1502);
  CHECK(o.inner.max_rotation_deg == Approx(30));
  CHECK(o.inner.count == 4);
}

TEST_CASE("a bad number names file, line, column, key, range and value", "[config]") {
  CHECK(mapping_error_of("name: x\ninner:\n  max_rotation_deg: abc\n") ==
        "t.yaml:3:21: inner.max_rotation_deg: expected a number in (0, 90], got \"abc\"");
  CHECK(mapping_error_of("inner: {max_rotation_deg: 0}\n")
            .find("expected a number in (0, 90], got \"0\"") != std::string::npos);
  CHECK(mapping_error_of("inner: {max_rotation_deg: 90}\n") == "no error");
}

TEST_CASE("integers are checked against their range and the field's type", "[config]") {
  CHECK(mapping_error_of("port: 70000\n") ==
        "t.yaml:1:7: port: expected an integer in [1, 65535], got \"70000\"");
  CHECK(mapping_error_of("port: 0\n").find("expected an integer in [1, 65535]") !=
        std::string::npos);
  CHECK(mapping_error_of("port: 1.5\n").find("got \"1.5\"") != std::string::npos);
}

TEST_CASE("unknown keys are errors that list the known ones", "[config]") {
  CHECK(mapping_error_of("inner:\n  countt: 3\n") ==
        "t.yaml:2:3: inner.countt: unknown key (known: max_rotation_deg, count)");
  CHECK(mapping_error_of("nme: x\n").find("t.yaml:1:1: nme: unknown key (known: name, enabled,") ==
        0);
}

TEST_CASE("wrong shapes, booleans and enums are reported with what was expected", "[config]") {
  CHECK(mapping_error_of("enabled: maybe\n") ==
        "t.yaml:1:10: enabled: expected true or false, got \"maybe\"");
  CHECK(mapping_error_of("color: blue\n") ==
        "t.yaml:1:8: color: expected one of red | green, got \"blue\"");
  CHECK(mapping_error_of("inner: 5\n") == "t.yaml:1:8: inner: expected a map, got \"5\"");
  CHECK(mapping_error_of("allow: 127.0.0.1\n").find("allow: expected a list") != std::string::npos);
  CHECK(mapping_error_of("allow: [a, [b]]\n").find("allow[1]: expected a string, got a list") !=
        std::string::npos);
}

TEST_CASE("a struct's own validate() is reported at its map", "[config]") {
  CHECK(mapping_error_of("inner:\n  count: 11\n  max_rotation_deg: 60\n") ==
        "t.yaml:2:3: inner: count and max_rotation_deg too large together");
}
