// SPDX-License-Identifier: Apache-2.0
// StorageFile: OpenCV FileStorage YAML/JSON read with yaml-cpp (why: storage_file.hpp).
#include "pipeline/storage_file.hpp"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

namespace labelpose {
namespace {

constexpr std::size_t kMaxFileBytes = 1 << 20;

/// "name:line" for a node yaml-cpp has a position for, else "name".
std::string where(const std::string& name, const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  if (mark.is_null()) return name;
  return name + ":" + std::to_string(mark.line + 1);
}

std::optional<long long> parse_integer(std::string_view s) {
  long long v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

/// A YAML / OpenCV number: decimal or exponent form, an optional sign, or YAML's .nan / .inf
/// (which cv::FileStorage writes for non-finite values; validation refuses them later).
std::optional<double> parse_number(std::string_view s) {
  if (s == ".nan" || s == ".NaN" || s == ".NAN") return std::numeric_limits<double>::quiet_NaN();
  bool negative = false;
  if (!s.empty() && (s[0] == '+' || s[0] == '-')) {
    negative = s[0] == '-';
    s.remove_prefix(1);
  }
  if (s == ".inf" || s == ".Inf" || s == ".INF") {
    return negative ? -std::numeric_limits<double>::infinity()
                    : std::numeric_limits<double>::infinity();
  }
  if (s.empty() || s[0] == '+' || s[0] == '-') return std::nullopt;
  double v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return negative ? -v : v;
}

/// The range of an OpenCV one-channel element type (dt), integers only; nullopt for f, d, h.
struct IntegerRange {
  double lo, hi;
};
std::optional<IntegerRange> integer_range(char dt) {
  switch (dt) {
    case 'u':
      return IntegerRange{0, 255};
    case 'c':
      return IntegerRange{-128, 127};
    case 'w':
      return IntegerRange{0, 65535};
    case 's':
      return IntegerRange{-32768, 32767};
    case 'i':
      return IntegerRange{-2147483648.0, 2147483647.0};
    default:
      return std::nullopt;
  }
}

/// The first key of the map `node` that it gives a second time, and the line of the first.
struct RepeatedKey {
  YAML::Node key;
  int first_line;
};
std::optional<RepeatedKey> repeated_key(const YAML::Node& node) {
  std::map<std::string, int> seen;  // key -> line
  for (const auto& kv : node) {
    const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : "";
    const auto [it, fresh] = seen.emplace(key, kv.first.Mark().line + 1);
    if (!fresh) return RepeatedKey{kv.first, it->second};
  }
  return std::nullopt;
}

/// Parser events are not needed, only where a second document starts.
class DocumentMarks : public YAML::EventHandler {
 public:
  void OnDocumentStart(const YAML::Mark& mark) override {
    if (++documents_ == 2) second_start = mark;
  }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
  YAML::Mark second_start;

 private:
  int documents_ = 0;
};

}  // namespace

Status check_storage_path(const std::string& path) {
  std::string lower = path;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  for (const char* ext : {".xml", ".gz"}) {
    if (lower.ends_with(ext)) {
      return Status::Fail(path +
                          ": XML and compressed files are not read back (labelposed reads "
                          "YAML or JSON): name it .yaml or .json");
    }
  }
  return Status::Ok();
}

StorageFile::StorageFile(std::string name, std::shared_ptr<const YAML::Node> root)
    : name_(std::move(name)), root_(std::move(root)) {}

Result<StorageFile> StorageFile::parse(std::string_view text, const std::string& name) {
  if (text.size() >= 2 && static_cast<unsigned char>(text[0]) == 0x1f &&
      static_cast<unsigned char>(text[1]) == 0x8b) {
    return Error{name + ": gzip-compressed; decompress it first (gunzip)"};
  }
  if (const auto nul = text.find('\0'); nul != std::string_view::npos) {
    return Error{name + ": contains a NUL byte at offset " + std::to_string(nul) +
                 " (not a text file)"};
  }
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return Error{name + ": empty file"};
  if (text[first] == '<') {
    return Error{name +
                 ": XML is not accepted: write the file as YAML or JSON (labelpose calibrate "
                 "writes YAML)"};
  }
  YAML::Node root;
  try {
    // Not YAML::LoadAll: yaml-cpp 0.7's LoadAll never returns on text such as "," (it asks the
    // parser for the next document for ever, one null document each time, until memory runs
    // out: fuzz_calibration). The parser itself is asked for two documents at most, to tell a
    // second one; YAML::Load then builds the first.
    const std::string owned(text);
    std::istringstream stream(owned);
    YAML::Parser parser(stream);
    DocumentMarks marks;
    if (parser.HandleNextDocument(marks) && parser.HandleNextDocument(marks)) {
      return Error{name + ":" + std::to_string(marks.second_start.line + 1) +
                   ": a second YAML document; the file must hold one"};
    }
    root = YAML::Load(owned);
  } catch (const YAML::Exception& e) {
    if (e.mark.is_null()) return Error{name + ": " + e.msg};
    return Error{name + ":" + std::to_string(e.mark.line + 1) + ":" +
                 std::to_string(e.mark.column + 1) + ": " + e.msg};
  } catch (const std::exception& e) {  // std::bad_alloc and the like: refused, not fatal
    return Error{name + ": cannot parse: " + e.what()};
  }
  if (root.IsNull()) return Error{name + ": no keys in the file"};
  if (!root.IsMap()) {
    return Error{where(name, root) + ": expected 'key: value' lines at the top level"};
  }
  for (const auto& kv : root)
    if (!kv.first.IsScalar()) return Error{where(name, kv.first) + ": a key must be a word"};
  if (const auto r = repeated_key(root)) {
    return Error{where(name, r->key) + ": " + r->key.Scalar() + ": given twice (first at line " +
                 std::to_string(r->first_line) + ")"};
  }
  return StorageFile(name, std::make_shared<const YAML::Node>(root));
}

Result<StorageFile> StorageFile::load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{path + ": cannot read"};
  // Read in pieces: a buffer of the largest size allowed would be written (and its pages
  // faulted in) for a file of a few kilobytes, 1.5 ms of a one-shot `labelpose detect`.
  std::string text;
  std::array<char, 64 * 1024> piece;
  while (in) {
    in.read(piece.data(), static_cast<std::streamsize>(piece.size()));
    text.append(piece.data(), static_cast<std::size_t>(in.gcount()));
    if (text.size() > kMaxFileBytes) {
      return Error{path + ": larger than 1 MiB; not a calibration file"};
    }
  }
  if (in.bad()) return Error{path + ": cannot read"};
  return parse(text, path);
}

bool StorageFile::has(const std::string& key) const { return bool((*root_)[key]); }

Status StorageFile::matrix(const std::string& key, int max_side, cv::Mat& out) const {
  out.release();
  const YAML::Node node = (*root_)[key];
  if (!node) return Status::Fail(name_ + ": missing key '" + key + "'");
  const std::string at = where(name_, node) + ": " + key + ": ";
  const std::string& tag = node.Tag();
  if (!node.IsMap() || !(tag.empty() || tag == "?" || tag == "!" || tag == "!opencv-matrix" ||
                         tag == "tag:yaml.org,2002:opencv-matrix")) {
    return Status::Fail(at + "not an opencv-matrix");
  }
  if (const auto r = repeated_key(node)) {
    return Status::Fail(at + (r->key.IsScalar() ? r->key.Scalar() : "") + " given twice");
  }
  for (const auto& kv : node) {
    const std::string field = kv.first.IsScalar() ? kv.first.Scalar() : "";
    if (field == "type_id") {
      if (!kv.second.IsScalar() || kv.second.Scalar() != "opencv-matrix")
        return Status::Fail(at + "not an opencv-matrix (type_id)");
    } else if (field != "rows" && field != "cols" && field != "dt" && field != "data") {
      return Status::Fail(at + "unknown field '" + field +
                          "' in an opencv-matrix (rows, cols, dt, data)");
    }
  }
  int dims[2] = {0, 0};
  for (int i = 0; i < 2; ++i) {
    const char* dim = i == 0 ? "rows" : "cols";
    const YAML::Node n = node[dim];
    const auto v = n && n.IsScalar() ? parse_integer(n.Scalar()) : std::nullopt;
    if (!v || *v < 1 || *v > max_side) {
      return Status::Fail(at + dim + " must be an integer 1.." + std::to_string(max_side));
    }
    dims[i] = static_cast<int>(*v);
  }
  const YAML::Node dt = node["dt"];
  if (!dt || !dt.IsScalar() || dt.Scalar().size() != 1 ||
      std::string_view("ucwsifdh").find(dt.Scalar()[0]) == std::string_view::npos) {
    return Status::Fail(at + "dt must be one element type of u, c, w, s, i, f, d, h");
  }
  const auto range = integer_range(dt.Scalar()[0]);
  const YAML::Node data = node["data"];
  const int count = dims[0] * dims[1];
  if (!data || !data.IsSequence()) return Status::Fail(at + "data must be a [ ... ] list");
  if (static_cast<int>(data.size()) != count) {
    return Status::Fail(at + "data holds " + std::to_string(data.size()) + " values, rows x cols " +
                        std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + " needs " +
                        std::to_string(count));
  }
  cv::Mat m(dims[0], dims[1], CV_64F);
  for (int i = 0; i < count; ++i) {
    const YAML::Node e = data[i];
    const auto v = e.IsScalar() ? parse_number(e.Scalar()) : std::nullopt;
    const std::string item = "data[" + std::to_string(i) + "]";
    if (!v) return Status::Fail(at + item + " is not a number");
    if (range && (*v != std::floor(*v) || *v < range->lo || *v > range->hi)) {
      return Status::Fail(at + item + " = " + e.Scalar() + " does not fit dt '" + dt.Scalar() +
                          "'");
    }
    m.at<double>(i / dims[1], i % dims[1]) = *v;
  }
  out = m;
  return Status::Ok();
}

Status StorageFile::optional_int(const std::string& key, int& out) const {
  const YAML::Node node = (*root_)[key];
  if (!node) return Status::Ok();
  const auto v = node.IsScalar() ? parse_integer(node.Scalar()) : std::nullopt;
  if (!v || *v < std::numeric_limits<int>::min() || *v > std::numeric_limits<int>::max()) {
    return Status::Fail(where(name_, node) + ": " + key + ": expected an integer");
  }
  out = static_cast<int>(*v);
  return Status::Ok();
}

Status StorageFile::optional_string(const std::string& key, std::string& out) const {
  const YAML::Node node = (*root_)[key];
  if (!node) return Status::Ok();
  if (!node.IsScalar()) return Status::Fail(where(name_, node) + ": " + key + ": expected a word");
  out = node.Scalar();
  return Status::Ok();
}

}  // namespace labelpose
