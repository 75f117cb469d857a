#!/usr/bin/env bash
# The cell as separate processes on this machine: a router on loopback and the four services as
# its clients, as they run on a lab's hosts. Waits until every service is up, shows the belief,
# runs for SECONDS (default 20), then stops everything.
#
#   deploy/local-cell.sh [SECONDS]
#
# Each service logs to $LOGS/<name>.log (default: a fresh folder under /tmp). Needs the binaries:
# it builds them first (cargo build --release --workspace).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-20}
cargo build --release --workspace --quiet
bin="${CARGO_TARGET_DIR:-target}/release"
logs=${LOGS:-$(mktemp -d /tmp/hrc-local-cell.XXXXXX)}
port=${HRC_ROUTER_PORT:-7447}
bus=(--mode client --connect "tcp/127.0.0.1:$port")

pids=()
stop() { kill "${pids[@]}" 2>/dev/null || true; wait 2>/dev/null || true; }
trap stop EXIT

"$bin/hrc" cell router --listen "tcp/127.0.0.1:$port" > "$logs/router.log" 2>&1 & pids+=($!)
# The services give up on a router that is not there yet (deploy/zenoh/client.json5 would wait).
for _ in $(seq 1 50); do
  "$bin/hrc" cell health --connect "tcp/127.0.0.1:$port" --timeout-ms 200 > /dev/null 2>&1 && break
  sleep 0.1
done
# The driver keeps its e-stop latch in the logs folder and, as a real arm's would, holds after it
# starts until the operator resumes (below).
"$bin/hrc-arm-driver" "${bus[@]}" --latch-file "$logs/latch.json" --first-start > "$logs/arm-driver.log" 2>&1 & pids+=($!)
"$bin/hrc-perception" "${bus[@]}" --source sim > "$logs/perception.log" 2>&1 & pids+=($!)
"$bin/hrc-intent" "${bus[@]}" --scene scenes/gift-wrapping.toml > "$logs/intent.log" 2>&1 & pids+=($!)
"$bin/hrc-planner" "${bus[@]}" --algorithm hindsight > "$logs/planner.log" 2>&1 & pids+=($!)

# Up once every service's liveliness token answers (each declares it when ready).
for _ in $(seq 1 50); do
  if "$bin/hrc" cell health --connect "tcp/127.0.0.1:$port" --all --timeout-ms 500 > "$logs/health.txt" 2>&1; then break; fi
  sleep 0.2
done
cat "$logs/health.txt"
"$bin/hrc" cell health --connect "tcp/127.0.0.1:$port" --all > /dev/null
# The operator's go-ahead (this router is open; on the secure one only the operator may).
"$bin/hrc" resume --connect "tcp/127.0.0.1:$port"
sleep 2
"$bin/hrc" belief --connect "tcp/127.0.0.1:$port"
sleep "$seconds"
echo "task events so far:"
grep -h 'task\|person' "$logs/planner.log" "$logs/perception.log" | sed 's/\x1b\[[0-9;]*m//g' | tail -5
echo "logs in $logs"
