// SPDX-License-Identifier: Apache-2.0
// The field tables: one per option struct of every module, YAML key == C++ field name.
//
// Ranges given here mirror the structs' own validate() so that a bad value is reported at the
// line of the value with what is expected; validate() still runs after each map (cross-field
// rules such as mser_max_area > mser_min_area live only there).
#pragma once

#include <opencv2/core.hpp>

#include "config/daemon_options.hpp"
#include "config/yaml_mapping.hpp"
#include "drivers/source_factory.hpp"
#include "pipeline/pipeline_options.hpp"
#include "pipeline/rotation_conventions.hpp"
#include "protocol/modbus_options.hpp"

namespace labelpose::config {

// ---- enums ---------------------------------------------------------------------------------

template <>
struct EnumNames<PipelineMethod> {
  static constexpr std::pair<PipelineMethod, const char*> names[] = {
      {PipelineMethod::fast, "fast"}, {PipelineMethod::paper, "paper"}};
};
template <>
struct EnumNames<BestLabelStrategy> {
  static constexpr std::pair<BestLabelStrategy, const char*> names[] = {
      {BestLabelStrategy::most_matches, "most_matches"},
      {BestLabelStrategy::nearest, "nearest"},
      {BestLabelStrategy::highest, "highest"},
      {BestLabelStrategy::least_tilt, "least_tilt"}};
};
template <>
struct EnumNames<RotationConvention> {
  static constexpr std::pair<RotationConvention, const char*> names[] = {
      {RotationConvention::kKukaABC, "kuka_abc"},
      {RotationConvention::kFanucWPR, "fanuc_wpr"},
      {RotationConvention::kQuaternion, "quaternion"},
      {RotationConvention::kRotationVector, "rotation_vector"}};
};
template <>
struct EnumNames<protocol::WordOrder> {
  static constexpr std::pair<protocol::WordOrder, const char*> names[] = {
      {protocol::WordOrder::kBig, "big"}, {protocol::WordOrder::kLittle, "little"}};
};
template <>
struct EnumNames<OutputFrame> {
  static constexpr std::pair<OutputFrame, const char*> names[] = {{OutputFrame::kCamera, "camera"},
                                                                  {OutputFrame::kRobot, "robot"}};
};
template <>
struct EnumNames<LogLevel> {
  static constexpr std::pair<LogLevel, const char*> names[] = {{LogLevel::kTrace, "trace"},
                                                               {LogLevel::kDebug, "debug"},
                                                               {LogLevel::kInfo, "info"},
                                                               {LogLevel::kWarn, "warn"},
                                                               {LogLevel::kError, "error"}};
};

// ---- values that are not structs -----------------------------------------------------------

/// A 3-vector is written as a list of three numbers: `up_axis: [0, -1, 0]`.
template <>
struct CustomDecoder<cv::Vec3d> {
  static void decode(const Source& src, const YAML::Node& node, const std::string& key,
                     cv::Vec3d& out);
};

/// `cameras:`: which keys exist depends on `driver` (files vs aravis), so `left`/`right` land in
/// SourceOptions::files or ::aravis; the issue fixes `cameras.left/right` for both drivers.
template <>
struct CustomDecoder<drivers::SourceOptions> {
  static void decode(const Source& src, const YAML::Node& node, const std::string& key,
                     drivers::SourceOptions& out);
};

// ---- pipeline ------------------------------------------------------------------------------

template <>
struct Mapping<DetectionOptions> {
  static const FieldTable<DetectionOptions>& fields();
};
template <>
struct Mapping<MatchingOptions> {
  static const FieldTable<MatchingOptions>& fields();
};
template <>
struct Mapping<ReconstructionOptions> {
  static const FieldTable<ReconstructionOptions>& fields();
};
template <>
struct Mapping<RefineOptions> {
  static const FieldTable<RefineOptions>& fields();
};
template <>
struct Mapping<PipelineOptions> {
  static const FieldTable<PipelineOptions>& fields();
};

// ---- drivers -------------------------------------------------------------------------------

template <>
struct Mapping<drivers::FileCameraOptions> {
  static const FieldTable<drivers::FileCameraOptions>& fields();
};
template <>
struct Mapping<drivers::RegionOptions> {
  static const FieldTable<drivers::RegionOptions>& fields();
};
template <>
struct Mapping<drivers::AravisCameraOptions> {
  static const FieldTable<drivers::AravisCameraOptions>& fields();
};

// ---- protocol and daemon -------------------------------------------------------------------

template <>
struct Mapping<protocol::ModbusOptions> {
  static const FieldTable<protocol::ModbusOptions>& fields();
};
template <>
struct Mapping<OutputOptions> {
  static const FieldTable<OutputOptions>& fields();
};
template <>
struct Mapping<DiagnosticsOptions> {
  static const FieldTable<DiagnosticsOptions>& fields();
};
template <>
struct Mapping<LogOptions> {
  static const FieldTable<LogOptions>& fields();
};
template <>
struct Mapping<ServerOptions> {
  static const FieldTable<ServerOptions>& fields();
};
template <>
struct Mapping<HttpOptions> {
  static const FieldTable<HttpOptions>& fields();
};

}  // namespace labelpose::config
