#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The README's demo: start labelposed on the sample scenes (config/demo.yaml), ask it for a label
# the way a robot PLC does (`labelpose trigger`), print the pose the robot would get (and the
# rendered truth of that scene, when data/sample has it), then stop the daemon.
# Environment: BUILD_DIR (default build), DEMO_PORT (default 1502, as in config/demo.yaml).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
port=${DEMO_PORT:-1502}
daemon_bin=$build/bin/labelposed
trigger_bin=$build/bin/labelpose
for b in "$daemon_bin" "$trigger_bin"; do
  [ -x "$b" ] || { echo "demo: $b not built (cmake -S . -B $build && cmake --build $build)" >&2; exit 2; }
done
[ -f data/sample/calib.yaml ] || { echo "demo: data/sample/calib.yaml is missing" >&2; exit 2; }

work=$(mktemp -d /tmp/labelpose-demo-XXXXXX)
config=config/demo.yaml
if [ "$port" != 1502 ]; then
  config=$work/demo.yaml
  sed "s/^  port: 1502/  port: $port/" config/demo.yaml > "$config"
fi
log=$work/labelposed.log
"$daemon_bin" --config "$config" 2> "$log" &
daemon_pid=$!
cleanup() {
  if kill -0 "$daemon_pid" 2>/dev/null; then
    kill -TERM "$daemon_pid"
    wait "$daemon_pid" || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT

echo "demo: labelposed (pid $daemon_pid) starting with $config ..."
for _ in $(seq 1 600); do
  grep -q "ready" "$log" 2>/dev/null && break
  if ! kill -0 "$daemon_pid" 2>/dev/null; then
    echo "demo: labelposed exited:" >&2; cat "$log" >&2; exit 1
  fi
  sleep 0.1
done
grep -q "ready" "$log" || { echo "demo: labelposed did not become ready:" >&2; cat "$log" >&2; exit 1; }

echo "demo: LOCATE over Modbus TCP (127.0.0.1:$port), as the robot PLC sends it:"
result=$("$trigger_bin" trigger --host 127.0.0.1 --port "$port")
echo "$result"

# The files driver serves the pairs in name order, so the first LOCATE sees the first scene.
first_left=$(ls data/sample/*/left.png 2>/dev/null | head -n 1)
truth=$(dirname "$first_left")/truth.json
if [ -f "$truth" ] && [ -x /usr/bin/python3 ]; then
  echo "demo: compared with the rendered truth of $(dirname "$first_left") (left camera frame):"
  /usr/bin/python3 - "$truth" "$result" <<'PY'
import json, math, sys
truth = json.load(open(sys.argv[1]))["labels"]
got = json.loads(sys.argv[2])
if "centroid_mm" not in got:
    print("  no label published (status %s)" % got.get("status"))
    sys.exit(0)
c = got["centroid_mm"]
def dist(t):
    return math.dist(c, t["centroid_mm"])
best = min(range(len(truth)), key=lambda i: dist(truth[i]))
t = truth[best]
z, tz = got["z_axis"], t["z_axis"]
dot = max(-1.0, min(1.0, sum(a * b for a, b in zip(z, tz))))
print("  published centroid  [%8.2f %8.2f %8.2f] mm" % tuple(c))
print("  truth label %-2d      [%8.2f %8.2f %8.2f] mm   (%d labels in the scene)"
      % ((best,) + tuple(t["centroid_mm"]) + (len(truth),)))
print("  centroid error %.2f mm, normal error %.2f deg" % (dist(t), math.degrees(math.acos(dot))))
PY
fi
echo "demo: daemon log:"
sed 's/^/  /' "$log"
