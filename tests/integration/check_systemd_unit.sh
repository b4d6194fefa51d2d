#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# ctest: systemd-analyze verify and security --offline=true on systemd/labelposed.service.
# usage: check_systemd_unit.sh verify|security|privileges UNIT LABELPOSED_BINARY [DROP_IN]
# DROP_IN (e.g. systemd/labelposed-port502.conf) is appended to the unit, as systemd merges it.
# The unit names /usr/sbin/labelposed; verify checks that executables exist, so a copy points at
# the binary just built (nothing else in the unit is changed).
set -euo pipefail
mode=$1 unit=$2 binary=$3 dropin=${4:-}
tmp=$(mktemp -d /tmp/labelpose-unit-XXXXXX)
trap 'rm -rf "$tmp"' EXIT
sed "s|/usr/sbin/labelposed|$binary|g" "$unit" ${dropin:+"$dropin"} > "$tmp/labelposed.service"
case $mode in
  verify)
    out=$(systemd-analyze verify "$tmp/labelposed.service" 2>&1) || { echo "$out"; exit 1; }
    # verify also reports problems as warnings with rc 0; any line about our unit is a failure.
    if grep -q "labelposed.service" <<<"$out"; then echo "$out"; exit 1; fi
    echo "verify: clean"
    ;;
  security)
    out=$(systemd-analyze security --offline=true "$tmp/labelposed.service" 2>&1)
    score=$(echo "$out" | sed -n 's/.*Overall exposure level for labelposed.service: \([0-9.]*\).*/\1/p')
    [ -n "$score" ] || { echo "$out"; echo "no score found"; exit 1; }
    echo "exposure score: $score (must be <= 2.0)"
    awk -v s="$score" 'BEGIN { exit !(s <= 2.0) }'
    ;;
  privileges)
    # Issue 7: a dedicated unprivileged user, no capability at all unless the drop-in for port
    # 502 grants CAP_NET_BIND_SERVICE, and the OS tree (with /etc/labelpose) read-only.
    out=$(systemd-analyze security --offline=true "$tmp/labelposed.service" 2>&1)
    need=("User=/DynamicUser=" "NoNewPrivileges=" "ProtectSystem=" "CapabilityBoundingSet=~CAP_SYS_ADMIN")
    if [ -z "$dropin" ]; then
      need+=("AmbientCapabilities=" "CapabilityBoundingSet=~CAP_NET_(BIND_SERVICE|BROADCAST|RAW)")
    fi
    # Here-strings, not `echo | grep -q`: grep -q exits at the first match, echo then dies of
    # SIGPIPE and pipefail fails the check at random.
    for item in "${need[@]}"; do
      grep -qF "✓ $item " <<<"$out" || { echo "$out"; echo "not hardened: $item"; exit 1; }
    done
    grep -q "strict read-only access to the OS file hierarchy" <<<"$out" ||
      { echo "ProtectSystem is not strict"; exit 1; }
    echo "privileges: ok (${#need[@]} settings checked${dropin:+, with $(basename "$dropin")})"
    ;;
  *) echo "unknown mode $mode"; exit 2 ;;
esac
