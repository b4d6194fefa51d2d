#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Runs issue 7's reliability and security checks and rewrites the table in docs/reliability.md
# (between the reliability-table markers). Every figure in that table comes from this script.
#
# usage: bench/reliability_report.sh [options]
#   --build DIR         normal build (ctest: security, systemd, load, faults)   [build]
#   --fuzz-build DIR    clang build with -DLABELPOSE_FUZZ=ON                   [build-fuzz]
#   --asan DIR          run the whole ctest suite in this ASan+UBSan build      [skip]
#   --tsan DIR          run the whole ctest suite in this TSan build            [skip]
#   --fuzz-seconds N    libFuzzer time per target                               [600]
#   --only fuzz|tests   run only the fuzz rows or only the ctest rows
#   --no-write          print the table, leave docs/reliability.md alone (CI)
#
# Rows of other programs: a ctest test labelled `reliability` (the load test, the fault
# injection tests) or bench/bench_load adds its own row by printing one line
#   reliability-row: | name | what | clients | requests | duration | faults injected | result |
# The rows listed in `pending` below stay in the table, marked as not yet run, until a program
# prints a row whose name starts with that row's name ("load", "fault: camera lost", ...).
set -euo pipefail
cd "$(dirname "$0")/.."
build=build fuzz_build=build-fuzz asan="" tsan="" fuzz_seconds=600 only="" write=1
while [ $# -gt 0 ]; do
  case $1 in
    --build) build=$2; shift ;;
    --fuzz-build) fuzz_build=$2; shift ;;
    --asan) asan=$2; shift ;;
    --tsan) tsan=$2; shift ;;
    --fuzz-seconds) fuzz_seconds=$2; shift ;;
    --only) only=$2; shift ;;
    --no-write) write=0 ;;
    *) echo "reliability_report: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
doc=docs/reliability.md
tmp=$(mktemp -d /tmp/labelpose-reliability-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
rows=()
failures=0
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

# --- fuzzing: each target from its seed corpus (copied: the repository's corpus stays as is) ---
fuzz_targets=(modbus config calibration image pixels robot_poses)
declare -A fuzz_what=(
  [modbus]="Modbus TCP byte stream: MbapFramer + PlcProtocol + libmodbus reply"
  [config]="labelposed.yaml: config::parse_config"
  [calibration]="calibration + robot_from_cam files (OpenCV FileStorage)"
  [image]="files driver images: cv::imdecode + FileSource::grab"
  [pixels]="camera buffers: drivers::convert_pixels"
  [robot_poses]="hand-eye robot pose file: config::parse_robot_poses"
)
if [ "$only" != tests ]; then
  for t in "${fuzz_targets[@]}"; do
    exe=$fuzz_build/bin/fuzz_$t
    if [ ! -x "$exe" ]; then
      rows+=("| fuzz: $t | ${fuzz_what[$t]} | – | – | – | – | not built ($exe missing) |")
      failures=$((failures + 1))
      continue
    fi
    mkdir -p "$tmp/corpus-$t" "$tmp/crash-$t"
    seeds=$(find "tests/fuzz/corpus/$t" -type f | wc -l)
    log=$tmp/fuzz-$t.log
    set +e
    # -timeout: one input running 10 s is a hang; -rss_limit_mb: 2 GB is an out-of-memory.
    "$exe" -max_total_time="$fuzz_seconds" -print_final_stats=1 -timeout=10 -rss_limit_mb=2048 \
      -artifact_prefix="$tmp/crash-$t/" "$tmp/corpus-$t" "tests/fuzz/corpus/$t" >"$log" 2>&1
    rc=$?
    set -e
    execs=$(sed -n 's/^stat::number_of_executed_units: *\([0-9]*\).*/\1/p' "$log" | tail -1)
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | awk '{print $2}')
    corpus=$(find "$tmp/corpus-$t" -type f | wc -l)
    rss=$(sed -n 's/^stat::peak_rss_mb: *\([0-9]*\).*/\1/p' "$log" | tail -1)
    if [ $rc -eq 0 ]; then
      result="no crash, no hang, no rule broken (peak RSS ${rss:-?} MB)"
    else
      failures=$((failures + 1))
      artifact=$(ls "$tmp/crash-$t" 2>/dev/null | head -1)
      result="**FAILED** rc=$rc ${artifact:+($artifact)}: $(grep -m1 -E 'ERROR|broken rule|Sanitizer' "$log" | cut -c1-120)"
      [ -n "$artifact" ] && cp "$tmp/crash-$t/$artifact" "/tmp/labelpose-fuzz-$t-$artifact" &&
        result="$result, input kept in /tmp/labelpose-fuzz-$t-$artifact"
      tail -30 "$log" >&2
    fi
    rows+=("| fuzz: $t | ${fuzz_what[$t]} | $seeds seeds → $corpus inputs, $cov edges | $(printf "%'d" "${execs:-0}") executions | ${fuzz_seconds} s | – | $result |")
    echo "reliability_report: fuzz $t: ${execs:-0} executions in ${fuzz_seconds} s, rc $rc" >&2
  done
fi

# --- ctest runs ---
# ctest_row NAME WHAT DIR ARGS...: runs ctest, one row with the counts and the wall time.
ctest_row() {
  local name=$1 what=$2 dir=$3
  shift 3
  local log=$tmp/ctest-${name//[^a-z0-9]/_}.log start end rc summary
  start=$(date +%s)
  set +e
  (cd "$dir" && ctest --output-on-failure -j2 "$@") >"$log" 2>&1
  rc=$?
  set -e
  end=$(date +%s)
  summary=$(grep -E 'tests passed' "$log" | tail -1)
  [ -n "$summary" ] || summary="no tests ran"
  [ $rc -eq 0 ] || { failures=$((failures + 1)); tail -40 "$log" >&2; summary="**FAILED**: $summary"; }
  rows+=("| $name | $what | – | $(grep -cE 'Test +#' "$log") tests | $((end - start)) s | – | $summary |")
  # Rows that tests print for themselves (load test, fault injection).
  while IFS= read -r line; do rows+=("${line#*reliability-row: }"); done \
    < <(grep -o 'reliability-row: .*' "$log" || true)
}

if [ "$only" != fuzz ]; then
  if [ -n "$asan" ]; then
    # As .ci/run: the load test runs under TSan only (bench_load is not built in its ASan tree).
    ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
      ctest_row "ASan+UBSan, whole suite" "every ctest test but the load test, daemon and CLI built with the sanitizers" \
      "$asan" -E '^reliability:'
  fi
  if [ -n "$tsan" ]; then
    # As .ci/run: not the pipeline's tests (single-threaded under TSan, pipeline uninstrumented).
    TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/tsan.supp" \
      ctest_row "TSan, whole suite" "every ctest test but the pipeline's, load test included, daemon and CLI built with TSan" \
      "$tsan" -E '^(pipeline:|labelpose_tests_pipeline_NOT_BUILT-)'
  fi
  if [ -d "$build" ]; then
    ctest_row "security: network" "bind address, allowlist, read-only HMI, max_clients, idle and half-frame timeouts, random frames" \
      "$build" -R 'security:|allowlist|max_clients|idle clients|malformed frame|random frames|outside 0..2'
    ctest_row "security: systemd unit" "systemd-analyze verify + security, unprivileged user, port-502 drop-in" \
      "$build" -R 'systemd|unprivileged|CAP_NET_BIND'
    score=$(bash tests/integration/check_systemd_unit.sh security systemd/labelposed.service /bin/true | sed -n 's/exposure score: \([0-9.]*\).*/\1/p')
    score502=$(bash tests/integration/check_systemd_unit.sh security systemd/labelposed.service /bin/true systemd/labelposed-port502.conf | sed -n 's/exposure score: \([0-9.]*\).*/\1/p')
    rows+=("| systemd-analyze security --offline=true | labelposed.service / with labelposed-port502.conf | – | – | – | – | exposure $score / $score502 (must be ≤ 2.0) |")
    ctest_row "reliability tests (label reliability)" "load and fault-injection tests that print their own rows" "$build" -L reliability
    if [ -x "$build/bin/bench_load" ]; then
      log=$tmp/bench_load.log
      "$build/bin/bench_load" >"$log" 2>&1 || failures=$((failures + 1))
      while IFS= read -r line; do rows+=("${line#*reliability-row: }"); done \
        < <(grep -o 'reliability-row: .*' "$log" || true)
    fi
  fi
fi

# Issue 7's rows that other programs fill: "name|what". A row is pending until some program
# prints a row whose name starts with `name`.
pending=(
  "load|64 status pollers at 10 Hz + 1 PLC running LOCATE/SELECT back to back, 10 min"
  "fault: camera lost|Aravis GigE fake killed and restarted"
  "fault: incomplete frames|a camera that returns only incomplete frames"
  "fault: frame timeout|no frame within the grab timeout"
  "fault: disk full|diagnostics directory on a full file system"
  "fault: journal removed|the journal file deleted while the daemon runs"
  "fault: SIGHUP storm|reloads in a tight loop while LOCATEs run"
  "fault: PLC disconnect|a PLC that disconnects mid-handshake"
)
for p in "${pending[@]}"; do
  name=${p%%|*}
  found=0
  for r in "${rows[@]}"; do
    case $r in "| ${name}"*) found=1 ;; esac
  done
  [ $found -eq 1 ] || rows+=("| ${name} | ${p#*|} | – | – | – | – | not run yet (program pending) |")
done

table=$tmp/table.md
{
  echo "| test | what | clients / inputs | requests / executions | duration | faults injected | result |"
  echo "|---|---|---|---|---|---|---|"
  printf '%s\n' "${rows[@]}"
  echo
  echo "Generated by \`bench/reliability_report.sh\` on $(date -u +%Y-%m-%d) ($(nproc) cores, $(uname -m))."
} >"$table"
cat "$table"
if [ "$write" -eq 1 ]; then
  awk -v table="$table" '
    /<!-- reliability-table:begin -->/ { print; while ((getline l < table) > 0) print l; skip = 1; next }
    /<!-- reliability-table:end -->/ { skip = 0 }
    !skip { print }' "$doc" >"$tmp/doc.md"
  cp "$tmp/doc.md" "$doc"
  echo "reliability_report: wrote $doc" >&2
fi
[ $failures -eq 0 ] || { echo "reliability_report: $failures row(s) failed" >&2; exit 1; }
