#!/usr/bin/env bash
# The demo from a fresh Debian 12 machine: installs what is missing, builds patrold, starts
# it on the simulated lab (hardware/sim/scenes/paper_lab.json), teaches the reference tour,
# switches the simulated world to the variant with the paper's seven changes, runs the
# patrol, and leaves the daemon running with the alarms raised.
#
#   scripts/run-demo.sh [--listen HOST:PORT] [--state-dir DIR]
#
# The daemon's pid is in DIR/patrold.pid (stop it with `kill "$(cat DIR/patrold.pid)"`),
# its log in DIR/patrold.log. BUILD_DIR overrides the build folder (default build/).
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)

listen=127.0.0.1:8080
state_dir=var/demo
while [ $# -gt 0 ]; do
  case "$1" in
    --listen) listen=${2:?--listen needs HOST:PORT}; shift 2 ;;
    --listen=*) listen=${1#--listen=}; shift ;;
    --state-dir) state_dir=${2:?--state-dir needs a directory}; shift 2 ;;
    --state-dir=*) state_dir=${1#--state-dir=}; shift ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "run-demo.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
host=${listen%:*}
port=${listen##*:}
case "$host" in \[*\]) url_host=$host ;; *:*) url_host="[$host]" ;; *) url_host=$host ;; esac
[ -n "$host" ] || { host=127.0.0.1; url_host=$host; }
base="http://$url_host:$port"

say() { printf '\n== %s\n' "$*"; }

say "dependencies"
scripts/install-deps.sh demo

say "building patrold and patrolctl"
build_dir=${BUILD_DIR:-build}
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
# patrol_web stages the dashboard with three.js (npm) into "$build_dir/web".
cmake --build "$build_dir" -j "$(nproc)" --target patrold patrolctl patrol_web
web_dir="$(cd "$build_dir" && pwd)/web"
patrold="$build_dir/daemon/patrold/patrold"
patrolctl="$build_dir/daemon/patrolctl/patrolctl"

mkdir -p "$state_dir"
state_dir=$(cd "$state_dir" && pwd)
pid_file="$state_dir/patrold.pid"
if [ -f "$pid_file" ] && kill -0 "$(cat "$pid_file")" 2>/dev/null; then
  say "stopping the demo's previous patrold (pid $(cat "$pid_file"))"
  kill "$(cat "$pid_file")"
  for _ in $(seq 1 150); do kill -0 "$(cat "$pid_file")" 2>/dev/null || break; sleep 0.1; done
fi

config="$state_dir/patrold.yaml"
{
  echo "hardware:"
  echo "  mode: sim"
  echo "  sim: {scene: $repo/hardware/sim/scenes/paper_lab.json, variant: reference}"
  echo "api: {web_root: $web_dir}"
  echo "jobs: {workers: 1, queue: 8}"
} >"$config"

# Loopback: the simulated default lets clients in without a token. Any other address
# needs one: an admin token is made once and kept in the state directory.
auth=()
case "$host" in
  127.*|localhost|::1|\[::1\]) ;;
  *)
    token_file="$state_dir/demo-admin.token"
    if [ ! -s "$token_file" ]; then
      (umask 077; "$patrolctl" token create --role admin --name "demo-admin-$(date +%s)" \
        --state-dir "$state_dir" >"$token_file")
    fi
    auth=(-H "Authorization: Bearer $(cat "$token_file")")
    ;;
esac

say "starting patrold on $listen (state in $state_dir)"
nohup "$patrold" --config "$config" --listen "$listen" --state-dir "$state_dir" \
  >"$state_dir/patrold.log" 2>&1 &
echo $! >"$pid_file"
for _ in $(seq 1 600); do
  curl -sf "$base/health" >/dev/null 2>&1 && break
  kill -0 "$(cat "$pid_file")" 2>/dev/null || { cat "$state_dir/patrold.log" >&2; exit 1; }
  sleep 0.1
done
curl -sf "$base/health" >/dev/null || { echo "patrold did not answer on $base" >&2; exit 1; }

api() {  # METHOD PATH [JSON]
  local args=(-sS -X "$1" "${auth[@]}" -H 'Accept: application/json')
  [ $# -ge 3 ] && args+=(-H 'Content-Type: application/json' --data "$3")
  curl "${args[@]}" "$base$2"
}

wait_job() {  # JOB_ID WHAT
  local job state progress last=""
  while :; do
    job=$(api GET "/api/v1/jobs/$1")
    state=$(jq -r .state <<<"$job")
    progress=$(jq -r '(.progress * 100 | floor)' <<<"$job")
    if [ "$progress" != "$last" ]; then printf '\r  %s: %3s%%' "$2" "$progress"; last=$progress; fi
    case "$state" in
      succeeded) printf '\n'; return 0 ;;
      failed|cancelled) printf '\n'; echo "$2 $state: $(jq -r .error <<<"$job")" >&2; return 1 ;;
    esac
    sleep 2
  done
}

started=$(date +%s)
say "teaching the reference tour (route 'reference' of paper_lab, world 'reference')"
api PUT /api/v1/sim/world '{"variant": "reference"}' >/dev/null
model=$(api POST /api/v1/models "{\"name\": \"paper_lab $(date -u +%Y-%m-%dT%H:%M:%SZ)\"}")
model_id=$(jq -er .id <<<"$model") || { echo "cannot create the model: $model" >&2; exit 1; }
job=$(api POST "/api/v1/models/$model_id/run" '{"route": "reference"}')
wait_job "$(jq -er .job_id <<<"$job")" "teach + build model $model_id"
api GET "/api/v1/models/$model_id" | jq -c '{id, name, status, reference_scans}'

say "switching the simulated world to 'changed' (the paper's seven changes, darker light)"
api PUT /api/v1/sim/world '{"variant": "changed"}' | jq -c '{variant}'

say "patrolling (route 'patrol' of paper_lab)"
patrol=$(api POST /api/v1/patrols "{\"model_id\": $model_id}")
patrol_id=$(jq -er .id <<<"$patrol")
job=$(api POST "/api/v1/patrols/$patrol_id/run" '{"route": "patrol"}')
job_id=$(jq -er .job_id <<<"$job")
wait_job "$job_id" "patrol $patrol_id"
api GET "/api/v1/jobs/$job_id" | jq -c '.result.finish | {detections, regions, transient, alarms_raised}'

say "open alarms"
api GET "/api/v1/alarms?state=open&limit=100" |
  jq -r '.items[] | "  alarm \(.id): \(.kind) at (\(.centroid | map(.*100|round/100) | join(", "))) m, size \(.size_m*100|round/100) m"'

ui="$base/ui/"
say "done in $(( $(date +%s) - started )) s; patrold keeps running (pid $(cat "$pid_file"))"
echo "  dashboard: $ui"
echo "  API:       $base/api/v1/status   (OpenAPI: $base/api/v1/openapi.json)"
echo "  stop it:   kill $(cat "$pid_file")"
