# SPDX-License-Identifier: Apache-2.0
# labelposed configuration for a robot cell: two GigE cameras, robot-frame output, one recipe.
# Installed as /etc/labelpose/labelposed.yaml. Every key is described in docs/configuration.md;
# a key not listed there is an error. `labelposed --check-config FILE` validates a file.

# The stereo calibration (`labelpose calibrate` writes it). x_right = R * x_left + T, mm.
calibration: /etc/labelpose/calib.yaml

cameras:
  driver: aravis                 # aravis | files
  left:  {id: "Basler-40012345", exposure_us: 8000, gain_db: 0}
  right: {id: "Basler-40012346", exposure_us: 8000, gain_db: 0}
  trigger: software              # software | hardware | freerun
  timeout_ms: 2000               # no frame for this long: the camera is lost (CAMERA_ERROR)

pipeline:                        # recipe 0; every recipe below overlays these values
  method: fast                   # fast | paper
  best_label: most_matches       # most_matches | nearest | highest | least_tilt
  up_axis: [0, -1, 0]            # "up" in the left camera frame, for best_label: highest
  threads: 2
  matching:
    max_rotation_deg: 20
  refine: {edges: true, photometric: true}

recipes:                         # the PLC selects one with RECIPE (command 4, argument = number)
  - number: 1
    name: small-labels
    pipeline:
      detection: {mser_min_area: 200}

modbus:
  listen: 0.0.0.0
  port: 1502
  word_order: big                # big: high word first (most PLCs) | little
  rotation: kuka_abc             # kuka_abc | fanuc_wpr | quaternion | rotation_vector
  allow: [192.168.10.0/24]       # PLCs that may write; empty = anyone
  readonly_allow: [192.168.20.5] # HMIs: read only
  max_clients: 32
  idle_timeout_s: 60

output:
  frame: robot                   # camera | robot
  robot_from_cam: /etc/labelpose/robot_from_cam.yaml   # written by `labelpose handeye`
  journal: /var/lib/labelpose/results.jsonl            # one JSON line per request

diagnostics:
  dir: /var/lib/labelpose/diagnostics   # annotated images of recent and failed requests
  keep: 20
  keep_failed: 100

log:
  level: info                    # trace | debug | info | warn | error

server:
  grab_timeout_ms: 2000
  reconnect_interval_ms: 1000
