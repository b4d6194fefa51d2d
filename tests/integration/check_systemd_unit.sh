#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# ctest: systemd-analyze verify and security --offline=true on systemd/labelposed.service.
# usage: check_systemd_unit.sh verify|security UNIT LABELPOSED_BINARY
# The unit names /usr/sbin/labelposed; verify checks that executables exist, so a copy points at
# the binary just built (nothing else in the unit is changed).
set -euo pipefail
mode=$1 unit=$2 binary=$3
tmp=$(mktemp -d /tmp/labelpose-unit-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
sed "s|/usr/sbin/labelposed|$binary|g" "$unit" > "$tmp/labelposed.service"
case $mode in
  verify)
    out=$(systemd-analyze verify "$tmp/labelposed.service" 2>&1) || { echo "$out"; exit 1; }
    # verify also reports problems as warnings with rc 0; any line about our unit is a failure.
    if echo "$out" | grep -q "labelposed.service"; then echo "$out"; exit 1; fi
    echo "verify: clean"
    ;;
  security)
    out=$(systemd-analyze security --offline=true "$tmp/labelposed.service" 2>&1)
    score=$(echo "$out" | sed -n 's/.*Overall exposure level for labelposed.service: \([0-9.]*\).*/\1/p')
    [ -n "$score" ] || { echo "$out"; echo "no score found"; exit 1; }
    echo "exposure score: $score (must be <= 2.0)"
    awk -v s="$score" 'BEGIN { exit !(s <= 2.0) }'
    ;;
  *) echo "unknown mode $mode"; exit 2 ;;
esac
