# SPDX-License-Identifier: Apache-2.0
# The embedded demo: labelposed on the files driver with the rendered sample scenes in data/sample/.
# Run from the repository root (relative paths are relative to the working directory):
#   build/bin/labelposed --config config/demo.yaml      (or simply: tools/demo.sh)
calibration: data/sample/calib.yaml
cameras:
  driver: files
  left:  {glob: "data/sample/*/left.png"}
  right: {glob: "data/sample/*/right.png"}
  loop: true
pipeline:
  method: fast
  best_label: most_matches
modbus:
  listen: 127.0.0.1      # the demo serves this machine only
  port: 1502
output:
  frame: camera
  journal: ""            # tools/demo.sh passes its own via a copy of this file when it wants one
diagnostics:
  dir: ""
log:
  level: info
