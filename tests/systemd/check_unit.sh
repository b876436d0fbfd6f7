#!/usr/bin/env bash
# check_unit.sh UNIT.in BINARY MAX_EXPOSURE: the unit passes `systemd-analyze verify` and
# `systemd-analyze security --offline=yes` rates it at most MAX_EXPOSURE. Exit 77 (skip)
# where systemd-analyze is missing.
set -euo pipefail
unit_in=$1 binary=$2 max=$3
command -v systemd-analyze >/dev/null || { echo "systemd-analyze not found: skipped"; exit 77; }
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
sed "s|@PATROLD_BINARY@|$binary|" "$unit_in" > "$dir/patrold.service"

systemd-analyze verify "$dir/patrold.service"
echo "verify: OK"

out=$(systemd-analyze security --offline=yes "$dir/patrold.service" 2>&1)
score=$(sed -n 's/.*Overall exposure level for patrold.service: \([0-9.]*\).*/\1/p' <<<"$out")
[ -n "$score" ] || { echo "no exposure level in:"; echo "$out"; exit 1; }
echo "exposure: $score (at most $max)"
awk -v s="$score" -v m="$max" 'BEGIN { exit !(s <= m) }' || { echo "$out"; exit 1; }
