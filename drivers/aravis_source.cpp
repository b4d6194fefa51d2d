// SPDX-License-Identifier: Apache-2.0
// AravisStereoSource: two GenICam cameras through Aravis, paired by request or by timestamp.
#include "drivers/aravis_source.hpp"

#include <arv.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "drivers/frame_pairing.hpp"
#include "drivers/json_text.hpp"
#include "drivers/pixel_conversion.hpp"

namespace labelpose::drivers {

std::string AravisCameraOptions::validate(const std::string& prefix) const {
  const int selectors = int(!id.empty()) + int(!serial.empty()) + int(!address.empty());
  if (selectors != 1) return prefix + ": give exactly one of id, serial, address";
  static const char* kFormats[] = {"Mono8", "RGB8", "BayerRG8", "BayerBG8", "BayerGR8", "BayerGB8"};
  bool known = false;
  for (const char* f : kFormats) known = known || pixel_format == f;
  if (!known) {
    return prefix + ".pixel_format: expected Mono8, RGB8, BayerRG8, BayerBG8, BayerGR8 or " +
           "BayerGB8, got '" + pixel_format + "'";
  }
  if (output != "gray" && output != "bgr") {
    return prefix + ".output: expected 'gray' or 'bgr', got '" + output + "'";
  }
  if (region.x < 0 || region.y < 0 || region.width < 0 || region.height < 0) {
    return prefix + ".region: x, y, width, height must be >= 0";
  }
  if (binning < 1 || binning > 16) return prefix + ".binning: expected 1..16";
  if (!(exposure_us >= 0) || !std::isfinite(exposure_us)) {
    return prefix + ".exposure_us: expected a number >= 0 (0 = leave the camera's value)";
  }
  if (!std::isfinite(gain_db)) return prefix + ".gain_db: expected a number";
  if (!(frame_rate >= 0) || !std::isfinite(frame_rate)) {
    return prefix + ".frame_rate: expected a number >= 0 (0 = leave the camera's value)";
  }
  if (packet_size < 0 || packet_size > 65535) return prefix + ".packet_size: expected 0..65535";
  if (packet_delay < 0) return prefix + ".packet_delay: expected ns >= 0";
  for (const auto& [name, value] : features) {
    if (name.empty()) return prefix + ".features: empty feature name";
  }
  return "";
}

std::string AravisStereoOptions::validate() const {
  if (auto e = left.validate("cameras.left"); !e.empty()) return e;
  if (auto e = right.validate("cameras.right"); !e.empty()) return e;
  if (trigger != "software" && trigger != "hardware" && trigger != "freerun") {
    return "cameras.trigger: expected software, hardware or freerun, got '" + trigger + "'";
  }
  if (trigger == "hardware" && trigger_source.empty()) {
    return "cameras.trigger_source: required for trigger: hardware (e.g. Line0)";
  }
  if (!(sync_tolerance_ms > 0) || !std::isfinite(sync_tolerance_ms)) {
    return "cameras.sync_tolerance_ms: expected a number > 0";
  }
  if (buffer_count < 2 || buffer_count > 256) return "cameras.buffer_count: expected 2..256";
  if (timeout_ms < 10) return "cameras.timeout_ms: expected >= 10";
  if (reconnect_min_ms < 1) return "cameras.reconnect_min_ms: expected >= 1";
  if (reconnect_max_ms < reconnect_min_ms) {
    return "cameras.reconnect_max_ms: expected >= reconnect_min_ms";
  }
  return "";
}

// ---------------------------------------------------------------------------------------------
// Threads (see docs/cameras.md):
//  - owner thread: open/start/grab/stop/close. grab() triggers (software mode) and waits on
//    `cv` for the poller threads to deliver frames.
//  - one poller thread per camera: pops finished buffers from the Aravis stream, drops and
//    counts incomplete ones, converts the rest into a CameraFrame and queues it (bounded).
//  - supervisor thread (while started): turns a loss report into state kLost, tears the cameras
//    down and reconnects them with back-off, re-applying every setting.
//  - Aravis's own threads: the stream receive thread and the GigE heartbeat thread, whose
//    "control-lost" signal only sets an atomic flag here.
// `control_mutex` serializes every use of the camera control channels (GenICam node trees are
// not thread-safe); `mutex` guards queues, counters and the settings snapshot.
// ---------------------------------------------------------------------------------------------

namespace {

using Clock = std::chrono::steady_clock;

std::string take_error(GError*& error) {
  std::string msg = error != nullptr ? error->message : "unknown error";
  if (error != nullptr) g_clear_error(&error);
  return msg;
}

// One connected camera: owned by whoever holds Impl::control_mutex (or by the supervisor
// while it builds a replacement that nobody else can see yet).
struct Camera {
  std::string side;  // "left" | "right", for messages
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  gulong lost_handler = 0;
  std::atomic<bool> control_lost{false};
  std::atomic<bool> poll{false};
  std::thread poller;
  std::string settings_json;  // read back after configuring
  std::string description;    // how it was opened, e.g. "127.0.0.2 (Aravis Fake GV01)"
};

void on_control_lost(ArvDevice* /*device*/, gpointer user_data) {
  // Called on Aravis's heartbeat thread: only flag it, the supervisor does the work.
  static_cast<Camera*>(user_data)->control_lost.store(true);
}

}  // namespace

struct AravisStereoSource::Impl {
  AravisStereoOptions options;
  std::unique_ptr<Camera> cams[2];

  std::mutex control_mutex;

  mutable std::mutex mutex;
  std::condition_variable cv;
  std::deque<CameraFrame> queues[2];
  SourceCounters counters;
  std::string settings_snapshot = "{}";
  std::string lost_reason;
  std::string last_loss;       // guarded by mutex: the last loss's reason, kept after the reconnect
  bool lost_reported = false;  // guarded by mutex; wakes the supervisor
  bool quit = false;           // guarded by mutex
  std::uint64_t sequence = 0;
  Clock::time_point last_frame[2];

  std::atomic<SourceState> state{SourceState::kClosed};
  std::thread supervisor;

  // -- connecting and configuring (any thread that owns the Camera being built) --------------

  std::string connect(const AravisCameraOptions& o, Camera& cam);
  std::string configure(const AravisCameraOptions& o, Camera& cam);
  std::string start_stream(Camera& cam, int index);
  void stop_stream(Camera& cam);
  void disconnect(Camera& cam);
  std::string build(int index, std::unique_ptr<Camera>& out);

  void poll_loop(Camera* cam, int index);
  void supervise();
  void report_lost(const std::string& reason);
  bool probe(Camera& cam);
};

std::string AravisStereoSource::Impl::connect(const AravisCameraOptions& o, Camera& cam) {
  const std::string key = "cameras." + cam.side;
  std::string name;
  if (!o.address.empty()) {
    name = o.address;
  } else {
    // A GigE camera found by discovery is opened by its address: opening by id goes through
    // whichever interface answered discovery first, which need not be the one that streams.
    if (o.id.rfind("Fake", 0) == 0) arv_enable_interface("Fake");
    arv_update_device_list();
    const unsigned n = arv_get_n_devices();
    std::string seen;
    for (unsigned i = 0; i < n && name.empty(); ++i) {
      const char* id = arv_get_device_id(i);
      const char* serial = arv_get_device_serial_nbr(i);
      const char* address = arv_get_device_address(i);
      const char* protocol = arv_get_device_protocol(i);
      const bool match = o.serial.empty() ? (id != nullptr && o.id == id)
                                          : (serial != nullptr && o.serial == serial);
      if (match) {
        const bool gige = protocol != nullptr && std::string(protocol) == "GigEVision";
        name = gige && address != nullptr && *address ? address : (id != nullptr ? id : "");
      }
      seen += std::string(seen.empty() ? "" : ", ") + (id ? id : "?") + " (serial " +
              (serial ? serial : "?") + ")";
    }
    if (name.empty()) {
      return key +
             (o.serial.empty() ? ".id: no camera with id '" + o.id + "'"
                               : ".serial: no camera with serial '" + o.serial + "'") +
             " (found: " + (seen.empty() ? "none" : seen) + "; see `labelpose cameras`)";
    }
  }
  GError* error = nullptr;
  cam.camera = arv_camera_new(name.c_str(), &error);
  if (cam.camera == nullptr) {
    return key + ": cannot open camera '" + name + "': " + take_error(error);
  }
  ArvDevice* device = arv_camera_get_device(cam.camera);
  // Without this Aravis writes out-of-range values silently and the camera clamps or ignores
  // them; a setting the camera cannot take must be an open() error naming the key.
  arv_device_set_range_check_policy(device, ARV_RANGE_CHECK_POLICY_ENABLE);
  cam.control_lost = false;
  cam.lost_handler = g_signal_connect(device, "control-lost", G_CALLBACK(on_control_lost), &cam);
  const char* vendor = arv_camera_get_vendor_name(cam.camera, nullptr);
  const char* serial = arv_camera_get_device_serial_number(cam.camera, nullptr);
  cam.description = name + " (" + (vendor ? vendor : "?") + " " + (serial ? serial : "?") + ")";
  return "";
}

std::string AravisStereoSource::Impl::configure(const AravisCameraOptions& o, Camera& cam) {
  const std::string key = "cameras." + cam.side;
  ArvCamera* c = cam.camera;
  GError* error = nullptr;
  const auto fail = [&](const std::string& what) {
    return key + "." + what + ": " + take_error(error) + " (camera " + cam.description + ")";
  };
  // The camera may keep settings of a previous client: stop and reset what we depend on.
  arv_camera_stop_acquisition(c, nullptr);
  if (arv_camera_is_gv_device(c)) {
    if (o.auto_packet_size) {
      arv_camera_gv_auto_packet_size(c, &error);
      if (error) return fail("auto_packet_size");
    } else if (o.packet_size > 0) {
      arv_camera_gv_set_packet_size(c, o.packet_size, &error);
      if (error) return fail("packet_size");
    }
    if (o.packet_delay > 0) {
      arv_camera_gv_set_packet_delay(c, o.packet_delay, &error);
      if (error) return fail("packet_delay");
    }
  }
  arv_camera_set_pixel_format_from_string(c, o.pixel_format.c_str(), &error);
  if (error) return fail("pixel_format");
  if (arv_camera_is_binning_available(c, nullptr)) {
    arv_camera_set_binning(c, o.binning, o.binning, &error);
    if (error) return fail("binning");
  } else if (o.binning != 1) {
    return key + ".binning: this camera has no binning (camera " + cam.description + ")";
  }
  int sensor_w = 0;
  int sensor_h = 0;
  arv_camera_get_sensor_size(c, &sensor_w, &sensor_h, &error);
  if (error) return fail("region");
  const int w = o.region.width > 0 ? o.region.width : sensor_w / o.binning - o.region.x;
  const int h = o.region.height > 0 ? o.region.height : sensor_h / o.binning - o.region.y;
  arv_camera_set_region(c, o.region.x, o.region.y, w, h, &error);
  if (error) return fail("region");
  int got_x = 0, got_y = 0, got_w = 0, got_h = 0;
  arv_camera_get_region(c, &got_x, &got_y, &got_w, &got_h, &error);
  if (error) return fail("region");
  if (got_x != o.region.x || got_y != o.region.y || got_w != w || got_h != h) {
    return key + ".region: asked for x " + std::to_string(o.region.x) + " y " +
           std::to_string(o.region.y) + " " + std::to_string(w) + "x" + std::to_string(h) +
           ", camera " + cam.description + " has x " + std::to_string(got_x) + " y " +
           std::to_string(got_y) + " " + std::to_string(got_w) + "x" + std::to_string(got_h) +
           " (sensor " + std::to_string(sensor_w) + "x" + std::to_string(sensor_h) + ")";
  }
  if (o.exposure_us > 0) {
    arv_camera_set_exposure_time(c, o.exposure_us, &error);
    if (error) return fail("exposure_us");
  }
  if (o.gain_db >= 0 && arv_camera_is_gain_available(c, nullptr)) {
    arv_camera_set_gain(c, o.gain_db, &error);
    if (error) return fail("gain_db");
  }
  // Frame rate before the trigger: setting a frame rate switches triggering off on some models.
  if (o.frame_rate > 0 && options.trigger == "freerun") {
    arv_camera_set_frame_rate(c, o.frame_rate, &error);
    if (error) return fail("frame_rate");
  }
  arv_camera_set_acquisition_mode(c, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
  if (error) return fail("acquisition_mode");
  if (options.trigger == "software") {
    arv_camera_set_trigger(c, "Software", &error);
  } else if (options.trigger == "hardware") {
    arv_camera_set_trigger(c, options.trigger_source.c_str(), &error);
  } else {
    arv_camera_clear_triggers(c, &error);
  }
  if (error) {
    return "cameras.trigger: " + take_error(error) + " (camera " + cam.description + ")";
  }
  ArvDevice* device = arv_camera_get_device(c);
  for (const auto& [name, value] : o.features) {
    const std::string fkey = key + ".features." + name;
    ArvGcNode* node = arv_device_get_feature(device, name.c_str());
    if (node == nullptr || !ARV_IS_GC_FEATURE_NODE(node)) {
      return fkey + ": unknown feature on camera " + cam.description;
    }
    auto* feature = ARV_GC_FEATURE_NODE(node);
    const ArvGcAccessMode mode = arv_gc_feature_node_get_actual_access_mode(feature);
    if (mode == ARV_GC_ACCESS_MODE_RO) {
      return fkey + ": read-only feature on camera " + cam.description;
    }
    arv_gc_feature_node_set_value_from_string(feature, value.c_str(), &error);
    if (error) {
      return fkey + ": cannot set '" + value + "': " + take_error(error) + " (camera " +
             cam.description + ")";
    }
  }

  // Read everything back: what the camera accepted is what gets recorded with each grab.
  std::ostringstream js;
  const auto str = [](const char* s) { return json_string(s != nullptr ? s : ""); };
  int rx = 0, ry = 0, rw = 0, rh = 0, bx = 1, by = 1;
  arv_camera_get_region(c, &rx, &ry, &rw, &rh, nullptr);
  if (arv_camera_is_binning_available(c, nullptr)) arv_camera_get_binning(c, &bx, &by, nullptr);
  js << "{\"device_id\":" << str(arv_camera_get_device_id(c, nullptr))
     << ",\"vendor\":" << str(arv_camera_get_vendor_name(c, nullptr))
     << ",\"model\":" << str(arv_camera_get_model_name(c, nullptr))
     << ",\"serial\":" << str(arv_camera_get_device_serial_number(c, nullptr))
     << ",\"opened_as\":" << json_string(cam.description)
     << ",\"pixel_format\":" << str(arv_camera_get_pixel_format_as_string(c, nullptr))
     << ",\"region\":{\"x\":" << rx << ",\"y\":" << ry << ",\"width\":" << rw
     << ",\"height\":" << rh << "},\"binning\":" << bx
     << ",\"exposure_us\":" << arv_camera_get_exposure_time(c, nullptr) << ",\"gain\":"
     << (arv_camera_is_gain_available(c, nullptr) ? arv_camera_get_gain(c, nullptr) : 0.0)
     << ",\"frame_rate\":"
     << (arv_camera_is_frame_rate_available(c, nullptr) ? arv_camera_get_frame_rate(c, nullptr)
                                                        : 0.0);
  if (arv_camera_is_gv_device(c)) {
    js << ",\"packet_size\":" << arv_camera_gv_get_packet_size(c, nullptr)
       << ",\"packet_delay_ns\":" << arv_camera_gv_get_packet_delay(c, nullptr);
  }
  js << ",\"features\":{";
  bool first = true;
  for (const auto& [name, value] : o.features) {
    ArvGcNode* node = arv_device_get_feature(device, name.c_str());
    const char* back = arv_gc_feature_node_get_value_as_string(ARV_GC_FEATURE_NODE(node), nullptr);
    js << (first ? "" : ",") << json_string(name) << ":" << str(back);
    first = false;
  }
  js << "}}";
  cam.settings_json = js.str();
  return "";
}

std::string AravisStereoSource::Impl::start_stream(Camera& cam, int index) {
  const std::string key = "cameras." + cam.side;
  GError* error = nullptr;
  cam.stream = arv_camera_create_stream(cam.camera, nullptr, nullptr, &error);
  if (cam.stream == nullptr) {
    return key + ": cannot create the stream: " + take_error(error) + " (camera " +
           cam.description + ")";
  }
  const guint payload = arv_camera_get_payload(cam.camera, &error);
  if (error) return key + ": cannot read the payload size: " + take_error(error);
  for (int i = 0; i < options.buffer_count; ++i) {
    arv_stream_push_buffer(cam.stream, arv_buffer_new(payload, nullptr));
  }
  arv_camera_start_acquisition(cam.camera, &error);
  if (error) {
    return key + ": cannot start acquisition: " + take_error(error) + " (camera " +
           cam.description + ")";
  }
  {
    std::lock_guard lock(mutex);
    last_frame[index] = Clock::now();
  }
  cam.poll = true;
  cam.poller = std::thread([this, c = &cam, index] { poll_loop(c, index); });
  return "";
}

void AravisStereoSource::Impl::stop_stream(Camera& cam) {
  cam.poll = false;
  if (cam.poller.joinable()) cam.poller.join();
  if (cam.camera != nullptr && !cam.control_lost) {
    arv_camera_stop_acquisition(cam.camera, nullptr);
  }
  if (cam.stream != nullptr) {
    g_object_unref(cam.stream);
    cam.stream = nullptr;
  }
}

void AravisStereoSource::Impl::disconnect(Camera& cam) {
  stop_stream(cam);
  if (cam.camera != nullptr) {
    if (cam.lost_handler != 0) {
      g_signal_handler_disconnect(arv_camera_get_device(cam.camera), cam.lost_handler);
    }
    g_object_unref(cam.camera);
    cam.camera = nullptr;
    cam.lost_handler = 0;
  }
}

std::string AravisStereoSource::Impl::build(int index, std::unique_ptr<Camera>& out) {
  auto cam = std::make_unique<Camera>();
  cam->side = index == 0 ? "left" : "right";
  const AravisCameraOptions& o = index == 0 ? options.left : options.right;
  std::string e = connect(o, *cam);
  if (e.empty()) e = configure(o, *cam);
  if (!e.empty()) {
    disconnect(*cam);
    return e;
  }
  out = std::move(cam);
  return "";
}

void AravisStereoSource::Impl::poll_loop(Camera* cam, int index) {
  const bool bgr = (index == 0 ? options.left : options.right).output == "bgr";
  while (cam->poll) {
    // Short pops so stop() is prompt; the stream thread keeps receiving meanwhile.
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(cam->stream, 100000);
    if (buffer == nullptr) continue;
    if (arv_buffer_get_status(buffer) != ARV_BUFFER_STATUS_SUCCESS) {
      arv_stream_push_buffer(cam->stream, buffer);
      std::lock_guard lock(mutex);
      ++counters.incomplete_frames;
      continue;
    }
    size_t size = 0;
    const void* data = arv_buffer_get_image_data(buffer, &size);
    std::string error;
    CameraFrame frame;
    frame.image = convert_pixels(data, size, arv_buffer_get_image_width(buffer),
                                 arv_buffer_get_image_height(buffer),
                                 arv_buffer_get_image_pixel_format(buffer), bgr, error);
    frame.frame_id = arv_buffer_get_frame_id(buffer);
    frame.timestamp_ns = static_cast<std::int64_t>(arv_buffer_get_timestamp(buffer));
    arv_stream_push_buffer(cam->stream, buffer);
    std::lock_guard lock(mutex);
    if (frame.image.empty()) {
      ++counters.incomplete_frames;
      continue;
    }
    last_frame[index] = Clock::now();
    auto& q = queues[index];
    if (q.size() >= static_cast<std::size_t>(options.buffer_count)) {
      q.pop_front();
      ++counters.unpaired_frames;
    }
    q.push_back(std::move(frame));
    cv.notify_all();
  }
}

void AravisStereoSource::Impl::report_lost(const std::string& reason) {
  std::lock_guard lock(mutex);
  if (!lost_reported && state == SourceState::kStreaming) {
    lost_reported = true;
    lost_reason = reason;
    state = SourceState::kLost;
  }
  cv.notify_all();
}

bool AravisStereoSource::Impl::probe(Camera& cam) {
  // A cheap GenICam-free register read (the GigE bootstrap version register, address 0) that
  // fails after the control channel's own timeout when the camera is gone.
  if (cam.control_lost) return false;
  if (!arv_camera_is_gv_device(cam.camera)) return true;
  guint32 value = 0;
  return arv_device_read_register(arv_camera_get_device(cam.camera), 0, &value, nullptr);
}

void AravisStereoSource::Impl::supervise() {
  std::unique_lock lock(mutex);
  while (!quit) {
    cv.wait_for(lock, std::chrono::milliseconds(100));
    if (quit) break;
    if (state == SourceState::kStreaming) {
      for (auto& cam : cams) {
        if (cam && cam->control_lost && !lost_reported) {
          lost_reported = true;
          lost_reason = "camera " + cam->description + " lost its control channel";
          state = SourceState::kLost;
          cv.notify_all();
        }
      }
    }
    if (state != SourceState::kLost) continue;

    // Tear down: the owner thread sees kLost and no longer touches the cameras.
    lock.unlock();
    {
      std::lock_guard control(control_mutex);
      for (auto& cam : cams) {
        if (cam) disconnect(*cam);
      }
      std::lock_guard l(mutex);  // grab() reads camera names under `mutex`
      for (auto& cam : cams) cam.reset();
    }
    int backoff_ms = options.reconnect_min_ms;
    bool done = false;
    while (!done) {
      std::unique_ptr<Camera> fresh[2];
      std::string e = build(0, fresh[0]);
      if (e.empty()) e = build(1, fresh[1]);
      if (e.empty()) e = start_stream(*fresh[0], 0);
      if (e.empty()) e = start_stream(*fresh[1], 1);
      if (e.empty()) {
        std::lock_guard control(control_mutex);
        std::lock_guard l(mutex);
        cams[0] = std::move(fresh[0]);
        cams[1] = std::move(fresh[1]);
        queues[0].clear();
        queues[1].clear();
        settings_snapshot =
            "{\"left\":" + cams[0]->settings_json + ",\"right\":" + cams[1]->settings_json + "}";
        ++counters.reconnects;
        lost_reported = false;
        last_loss = lost_reason.substr(0, lost_reason.find("; reconnect"));
        lost_reason.clear();
        state = SourceState::kStreaming;
        done = true;
        break;
      }
      for (auto& f : fresh) {
        if (f) disconnect(*f);
      }
      std::unique_lock l(mutex);
      lost_reason =
          lost_reason.substr(0, lost_reason.find("; reconnect")) + "; reconnect failed: " + e;
      cv.wait_for(l, std::chrono::milliseconds(backoff_ms), [this] { return quit; });
      if (quit) break;
      backoff_ms = std::min(backoff_ms * 2, options.reconnect_max_ms);
    }
    lock.lock();
  }
}

AravisStereoSource::AravisStereoSource(AravisStereoOptions options)
    : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
}

AravisStereoSource::~AravisStereoSource() { close(); }

std::string AravisStereoSource::open() {
  Impl& m = *impl_;
  if (m.state != SourceState::kClosed) return "cameras: open() while already open";
  if (auto e = m.options.validate(); !e.empty()) return e;
  std::lock_guard control(m.control_mutex);
  for (int i = 0; i < 2; ++i) {
    if (auto e = m.build(i, m.cams[i]); !e.empty()) {
      for (auto& cam : m.cams) {
        if (cam) m.disconnect(*cam);
        cam.reset();
      }
      return e;
    }
  }
  std::lock_guard lock(m.mutex);
  m.settings_snapshot =
      "{\"left\":" + m.cams[0]->settings_json + ",\"right\":" + m.cams[1]->settings_json + "}";
  m.state = SourceState::kOpen;
  return "";
}

std::string AravisStereoSource::start() {
  Impl& m = *impl_;
  if (m.state == SourceState::kClosed) return "cameras: start() before open()";
  if (m.state != SourceState::kOpen) return "";
  {
    std::lock_guard control(m.control_mutex);
    for (int i = 0; i < 2; ++i) {
      if (auto e = m.start_stream(*m.cams[i], i); !e.empty()) {
        m.stop_stream(*m.cams[0]);
        m.stop_stream(*m.cams[1]);
        return e;
      }
    }
  }
  {
    std::lock_guard lock(m.mutex);
    m.quit = false;
    m.lost_reported = false;
    m.queues[0].clear();
    m.queues[1].clear();
    m.state = SourceState::kStreaming;
  }
  m.supervisor = std::thread([&m] { m.supervise(); });
  return "";
}

GrabResult AravisStereoSource::grab(std::chrono::milliseconds timeout) {
  Impl& m = *impl_;
  const auto lost_error = [&m] {
    std::lock_guard lock(m.mutex);
    return GrabError{GrabErrorCode::kCameraLost,
                     "cameras: lost (" + m.lost_reason + "); reconnecting in the background"};
  };
  const SourceState s = m.state;
  if (s == SourceState::kLost) return lost_error();
  if (s != SourceState::kStreaming) {
    return GrabError{GrabErrorCode::kNotStreaming, "cameras: grab() while not streaming"};
  }
  const auto deadline = Clock::now() + timeout;
  const bool software = m.options.trigger == "software";
  if (software) {
    std::lock_guard control(m.control_mutex);
    if (m.state != SourceState::kStreaming) return lost_error();
    {
      // Frames queued before this request belong to an earlier (timed-out) one.
      std::lock_guard lock(m.mutex);
      m.counters.unpaired_frames += m.queues[0].size() + m.queues[1].size();
      m.queues[0].clear();
      m.queues[1].clear();
    }
    for (auto& cam : m.cams) {
      GError* error = nullptr;
      arv_camera_software_trigger(cam->camera, &error);
      if (error) {
        m.report_lost("software trigger of camera " + cam->description +
                      " failed: " + take_error(error));
        return lost_error();
      }
    }
  }
  const auto tolerance_ns = static_cast<std::int64_t>(m.options.sync_tolerance_ms * 1e6);
  const PairPolicy policy =
      m.options.trigger == "freerun" ? PairPolicy::kNewest : PairPolicy::kOldest;
  std::unique_lock lock(m.mutex);
  while (true) {
    if (m.state != SourceState::kStreaming) {
      lock.unlock();
      return lost_error();
    }
    std::optional<FramePair> pair;
    if (software) {
      if (!m.queues[0].empty() && !m.queues[1].empty()) {
        pair = FramePair{std::move(m.queues[0].front()), std::move(m.queues[1].front())};
        m.queues[0].pop_front();
        m.queues[1].pop_front();
      }
    } else {
      pair = take_pair(m.queues[0], m.queues[1], tolerance_ns, policy, m.counters.unpaired_frames);
    }
    if (pair) {
      StereoFrame frame;
      frame.left = std::move(pair->left);
      frame.right = std::move(pair->right);
      frame.sequence = ++m.sequence;
      frame.source_name = m.cams[0]->description + " + " + m.cams[1]->description;
      ++m.counters.pairs;
      return frame;
    }
    if (m.cv.wait_until(lock, deadline) == std::cv_status::timeout) break;
  }
  ++m.counters.timeouts;
  // Which camera is silent, and is it still there? A failed probe makes this a loss.
  const bool have[2] = {!m.queues[0].empty(), !m.queues[1].empty()};
  const auto now = Clock::now();
  const bool stale[2] = {now - m.last_frame[0] > std::chrono::milliseconds(m.options.timeout_ms),
                         now - m.last_frame[1] > std::chrono::milliseconds(m.options.timeout_ms)};
  lock.unlock();
  std::string silent;
  {
    std::lock_guard control(m.control_mutex);
    if (m.state != SourceState::kStreaming) return lost_error();
    for (int i = 0; i < 2; ++i) {
      if (!have[i]) {
        if (!silent.empty()) silent += " and ";
        silent += m.cams[i]->side + " " + m.cams[i]->description;
      }
      // Silent after a trigger, or no frame for timeout_ms while streaming: is it still there?
      if (((software && !have[i]) || stale[i]) && !m.probe(*m.cams[i])) {
        m.report_lost("camera " + m.cams[i]->description + " does not answer");
        return lost_error();
      }
    }
  }
  std::string what = software ? "no frame from " + (silent.empty() ? "?" : silent)
                              : "no pair within sync_tolerance_ms " +
                                    std::to_string(m.options.sync_tolerance_ms) +
                                    (silent.empty() ? "" : " (silent: " + silent + ")");
  std::uint64_t incomplete = 0;
  {
    std::lock_guard l(m.mutex);
    incomplete = m.counters.incomplete_frames;
  }
  if (incomplete > 0) what += "; " + std::to_string(incomplete) + " incomplete frames so far";
  return GrabError{GrabErrorCode::kTimeout,
                   "cameras: timeout after " + std::to_string(timeout.count()) + " ms: " + what};
}

void AravisStereoSource::stop() {
  Impl& m = *impl_;
  if (m.state != SourceState::kStreaming && m.state != SourceState::kLost) return;
  {
    std::lock_guard lock(m.mutex);
    m.quit = true;
    m.cv.notify_all();
  }
  if (m.supervisor.joinable()) m.supervisor.join();
  std::lock_guard control(m.control_mutex);
  bool all = true;
  for (auto& cam : m.cams) {
    if (cam) {
      m.stop_stream(*cam);
    } else {
      all = false;
    }
  }
  std::lock_guard lock(m.mutex);
  m.queues[0].clear();
  m.queues[1].clear();
  // Stopped while lost and not yet reconnected: nothing is connected any more.
  m.state = all ? SourceState::kOpen : SourceState::kClosed;
}

void AravisStereoSource::close() {
  Impl& m = *impl_;
  stop();
  std::lock_guard control(m.control_mutex);
  for (auto& cam : m.cams) {
    if (cam) m.disconnect(*cam);
    cam.reset();
  }
  m.state = SourceState::kClosed;
}

SourceState AravisStereoSource::state() const { return impl_->state; }

SourceCounters AravisStereoSource::counters() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->counters;
}

std::string AravisStereoSource::settings_json() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->settings_snapshot;
}

std::string AravisStereoSource::last_loss() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->state == SourceState::kLost ? impl_->lost_reason : impl_->last_loss;
}

std::string AravisStereoSource::read_feature(bool right, const std::string& name,
                                             std::string& value) {
  Impl& m = *impl_;
  if (m.state == SourceState::kLost) return "cameras: lost";
  std::lock_guard control(m.control_mutex);
  Camera* cam = m.cams[right ? 1 : 0].get();
  if (cam == nullptr) return "cameras: not connected";
  ArvGcNode* node = arv_device_get_feature(arv_camera_get_device(cam->camera), name.c_str());
  if (node == nullptr || !ARV_IS_GC_FEATURE_NODE(node)) {
    return "unknown feature '" + name + "' on camera " + cam->description;
  }
  GError* error = nullptr;
  const char* text = arv_gc_feature_node_get_value_as_string(ARV_GC_FEATURE_NODE(node), &error);
  if (error) return "cannot read '" + name + "': " + take_error(error);
  value = text != nullptr ? text : "";
  return "";
}

}  // namespace labelpose::drivers
