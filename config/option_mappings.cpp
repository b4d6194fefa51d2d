// SPDX-License-Identifier: Apache-2.0
// The field tables of every option struct the daemon reads.
#include "config/option_mappings.hpp"

namespace labelpose::config {

void CustomDecoder<cv::Vec3d>::decode(const Source& src, const YAML::Node& node,
                                      const std::string& key, cv::Vec3d& out) {
  if (!node.IsSequence() || node.size() != 3)
    detail::fail_expected(src, node, key, "a list of three numbers [x, y, z]");
  cv::Vec3d v;
  for (int i = 0; i < 3; ++i)
    config::decode(src, node[i], key + "[" + std::to_string(i) + "]", v[i]);
  out = v;
}

namespace {

using drivers::AravisCameraOptions;
using drivers::AravisStereoOptions;
using drivers::FileCameraOptions;
using drivers::FileSourceOptions;
using drivers::SourceOptions;

// A field of a nested member: `cameras.loop` is SourceOptions::files.loop.
template <typename Outer, typename Inner, typename M>
Field<Outer> nested(std::string name, Inner Outer::*inner, M Inner::*member, Range range = {}) {
  return custom_field<Outer>(
      std::move(name),
      [inner, member, range](const Source& src, const YAML::Node& node, const std::string& key,
                             Outer& out) { decode(src, node, key, (out.*inner).*member, range); });
}

const FieldTable<SourceOptions>& files_table() {
  using S = SourceOptions;
  using F = FileSourceOptions;
  static const FieldTable<S> t = {
      field("driver", &S::driver),
      nested("left", &S::files, &F::left),
      nested("right", &S::files, &F::right),
      nested("directory", &S::files, &F::directory),
      nested("loop", &S::files, &F::loop),
      nested("color", &S::files, &F::color),
      nested("frame_period_ms", &S::files, &F::frame_period_ms, greater_than(0)),
      nested("fail_after", &S::files, &F::fail_after),
      nested("fail_count", &S::files, &F::fail_count),
      nested("lost_flag_file", &S::files, &F::lost_flag_file),
  };
  return t;
}

const FieldTable<SourceOptions>& aravis_table() {
  using S = SourceOptions;
  using A = AravisStereoOptions;
  static const FieldTable<S> t = {
      field("driver", &S::driver),
      nested("left", &S::aravis, &A::left),
      nested("right", &S::aravis, &A::right),
      nested("trigger", &S::aravis, &A::trigger),
      nested("trigger_source", &S::aravis, &A::trigger_source),
      nested("sync_tolerance_ms", &S::aravis, &A::sync_tolerance_ms, greater_than(0)),
      nested("buffer_count", &S::aravis, &A::buffer_count, at_least(1)),
      nested("timeout_ms", &S::aravis, &A::timeout_ms, at_least(1)),
      nested("reconnect_min_ms", &S::aravis, &A::reconnect_min_ms, at_least(1)),
      nested("reconnect_max_ms", &S::aravis, &A::reconnect_max_ms, at_least(1)),
  };
  return t;
}

}  // namespace

void CustomDecoder<SourceOptions>::decode(const Source& src, const YAML::Node& node,
                                          const std::string& key, SourceOptions& out) {
  if (node.IsNull()) return validate_after_read(src, node, key, out);
  if (!node.IsMap()) detail::fail_expected(src, node, key, "a map");
  // `driver` decides which keys exist, so it is read before the others.
  if (const YAML::Node d = node["driver"]; d) {
    const std::string dkey = join_key(key, "driver");
    config::decode(src, d, dkey, out.driver);
    if (out.driver != "files" && out.driver != "aravis")
      detail::fail_expected(src, d, dkey, "one of aravis | files");
  }
  read_fields(src, node, key, out, out.driver == "aravis" ? aravis_table() : files_table());
  validate_after_read(src, node, key, out);
}

const FieldTable<DetectionOptions>& Mapping<DetectionOptions>::fields() {
  using D = DetectionOptions;
  static const FieldTable<D> t = {
      field("mser_delta", &D::mser_delta, closed(1, 100)),
      field("mser_min_area", &D::mser_min_area, at_least(16)),
      field("mser_max_area", &D::mser_max_area, at_least(16)),
      field("detect_scale", &D::detect_scale, closed(0.1, 1)),
      field("max_aspect_ratio", &D::max_aspect_ratio, closed(1, 50)),
      field("rdp_epsilon", &D::rdp_epsilon, open(0, 0.2)),
      field("border_margin_px", &D::border_margin_px, closed(0, 200)),
      field("min_side_px", &D::min_side_px, at_least(3)),
      field("min_contrast", &D::min_contrast, Range{0, 255, false, true}),
      field("min_solidity", &D::min_solidity, open_closed(0, 1)),
      field("cut_corner_max_fraction", &D::cut_corner_max_fraction, open(0, 1)),
      field("corner_window_px", &D::corner_window_px, closed(1, 30)),
  };
  return t;
}

const FieldTable<MatchingOptions>& Mapping<MatchingOptions>::fields() {
  using M = MatchingOptions;
  static const FieldTable<M> t = {
      field("min_features_per_label", &M::min_features_per_label, at_least(4)),
      field("max_features_per_label", &M::max_features_per_label, closed(4, 100000)),
      field("max_rotation_deg", &M::max_rotation_deg, open_closed(0, 180)),
      field("max_octave_difference", &M::max_octave_difference, closed(0, 8)),
      field("ratio", &M::ratio, open_closed(0, 1)),
      field("epipolar_threshold_px", &M::epipolar_threshold_px, open(0, 100)),
      field("min_label_matches", &M::min_label_matches, at_least(3)),
      field("roi_margin_px", &M::roi_margin_px, closed(0, 200)),
      field("centroid_band_px", &M::centroid_band_px, greater_than(0)),
      field("feature_scale", &M::feature_scale, closed(0.25, 1)),
      field("track_corners", &M::track_corners),
  };
  return t;
}

const FieldTable<ReconstructionOptions>& Mapping<ReconstructionOptions>::fields() {
  using R = ReconstructionOptions;
  static const FieldTable<R> t = {
      field("plane_inlier_sigma", &R::plane_inlier_sigma, closed(1, 20)),
      field("ransac_iterations", &R::ransac_iterations, closed(1, 100000)),
      field("min_plane_points", &R::min_plane_points, at_least(3)),
      field("corner_weight", &R::corner_weight, closed(0, 1e6)),
      field("max_corner_transfer_px", &R::max_corner_transfer_px, greater_than(0)),
      field("min_print_spread", &R::min_print_spread, closed_open(0, 1)),
  };
  return t;
}

const FieldTable<RefineOptions>& Mapping<RefineOptions>::fields() {
  using R = RefineOptions;
  static const FieldTable<R> t = {field("edges", &R::edges), field("photometric", &R::photometric)};
  return t;
}

const FieldTable<PipelineOptions>& Mapping<PipelineOptions>::fields() {
  using P = PipelineOptions;
  static const FieldTable<P> t = {
      field("method", &P::method),     field("detection", &P::detection),
      field("matching", &P::matching), field("reconstruction", &P::reconstruction),
      field("refine", &P::refine),     field("best_label", &P::best_label),
      field("up_axis", &P::up_axis),   field("threads", &P::threads, closed(1, 64)),
  };
  return t;
}

const FieldTable<FileCameraOptions>& Mapping<FileCameraOptions>::fields() {
  static const FieldTable<FileCameraOptions> t = {field("glob", &FileCameraOptions::glob)};
  return t;
}

const FieldTable<drivers::RegionOptions>& Mapping<drivers::RegionOptions>::fields() {
  using R = drivers::RegionOptions;
  static const FieldTable<R> t = {
      field("x", &R::x, at_least(0)),
      field("y", &R::y, at_least(0)),
      field("width", &R::width, at_least(0)),
      field("height", &R::height, at_least(0)),
  };
  return t;
}

const FieldTable<AravisCameraOptions>& Mapping<AravisCameraOptions>::fields() {
  using A = AravisCameraOptions;
  static const FieldTable<A> t = {
      field("id", &A::id),
      field("serial", &A::serial),
      field("address", &A::address),
      field("pixel_format", &A::pixel_format),
      field("output", &A::output),
      field("region", &A::region),
      field("binning", &A::binning, at_least(1)),
      field("exposure_us", &A::exposure_us, at_least(0)),
      field("gain_db", &A::gain_db),
      field("frame_rate", &A::frame_rate, at_least(0)),
      field("packet_size", &A::packet_size, at_least(0)),
      field("packet_delay", &A::packet_delay, at_least(0)),
      field("auto_packet_size", &A::auto_packet_size),
      field("features", &A::features),
  };
  return t;
}

const FieldTable<protocol::ModbusOptions>& Mapping<protocol::ModbusOptions>::fields() {
  using M = protocol::ModbusOptions;
  static const FieldTable<M> t = {
      field("listen", &M::listen),
      field("port", &M::port, closed(0, 65535)),
      field("word_order", &M::word_order),
      field("rotation", &M::rotation),
      field("allow", &M::allow),
      field("readonly_allow", &M::readonly_allow),
      field("max_clients", &M::max_clients, at_least(1)),
      field("idle_timeout_s", &M::idle_timeout_s, at_least(0)),
      field("unit_id", &M::unit_id, closed(0, 255)),
  };
  return t;
}

const FieldTable<OutputOptions>& Mapping<OutputOptions>::fields() {
  using O = OutputOptions;
  static const FieldTable<O> t = {field("frame", &O::frame),
                                  field("robot_from_cam", &O::robot_from_cam),
                                  field("journal", &O::journal)};
  return t;
}

const FieldTable<DiagnosticsOptions>& Mapping<DiagnosticsOptions>::fields() {
  using D = DiagnosticsOptions;
  static const FieldTable<D> t = {field("dir", &D::dir), field("keep", &D::keep, at_least(0)),
                                  field("keep_failed", &D::keep_failed, at_least(0))};
  return t;
}

const FieldTable<LogOptions>& Mapping<LogOptions>::fields() {
  static const FieldTable<LogOptions> t = {field("level", &LogOptions::level)};
  return t;
}

const FieldTable<ServerOptions>& Mapping<ServerOptions>::fields() {
  using S = ServerOptions;
  static const FieldTable<S> t = {
      field("grab_timeout_ms", &S::grab_timeout_ms, at_least(1)),
      field("reconnect_interval_ms", &S::reconnect_interval_ms, at_least(1)),
  };
  return t;
}

const FieldTable<HttpOptions>& Mapping<HttpOptions>::fields() {
  using H = HttpOptions;
  static const FieldTable<H> t = {
      field("enabled", &H::enabled),
      field("listen", &H::listen),
      field("port", &H::port, closed(0, 65535)),
      field("allow_trigger", &H::allow_trigger),
      field("threads", &H::threads, closed(1, 64)),
  };
  return t;
}

}  // namespace labelpose::config
