#!/usr/bin/env bash
# Leave one single-joint sweep out: identify the model and calibrate the thresholds on every
# other contact-free log (static poses, Fourier trajectories, the other sweeps), then analyze
# the sweep left out (contact-free: every event is a false one) and the push log (4 pushes).
# Usage: examples/ur10e/leave_one_sweep_out.sh [OUT]   (needs ../shared/data/ur10e)
set -euo pipefail
cd "$(dirname "$0")/../.."
S=../shared/data/ur10e
OUT=${1:-out/ur10e/leave_one_sweep_out}
BIN=.venv/bin/sensorless
mkdir -p "$OUT"
printf "%-22s %-14s %-12s %s\n" "sweep left out" "false events" "push events" "warnings"
for j in 1 3 4 5 6; do
  others=()
  for k in 1 3 4 5 6; do [ "$k" != "$j" ] && others+=("$S/jointwise_joint_$k.csv"); done
  D=$OUT/joint_$j
  "$BIN" identify --robot examples/ur10e/robot.toml "$S"/moving_*.csv "${others[@]}" \
    --out "$D/identified" > "$D.identify.txt" 2>&1
  "$BIN" calibrate --robot "$D/identified/robot.toml" "$S"/static_pose_p*.csv "$S"/moving_*.csv \
    "${others[@]}" --out "$D/thresholds.toml" --margin auto --folds file > "$D.calibrate.txt"
  "$BIN" analyze --robot "$D/identified/robot.toml" --thresholds "$D/thresholds.toml" \
    "$S/jointwise_joint_$j.csv" --out "$D/sweep" > /dev/null
  "$BIN" analyze --robot "$D/identified/robot.toml" --thresholds "$D/thresholds.toml" \
    "$S/collision_push_pose_1.csv" --out "$D/push" > /dev/null
  .venv/bin/python - "$D" "$j" <<'PY'
import json, sys
d, j = sys.argv[1], sys.argv[2]
sweep = json.load(open(f"{d}/sweep/summary.json"))
push = json.load(open(f"{d}/push/summary.json"))
codes = ",".join(w["code"] for w in sweep["warnings"]) or "-"
print(f"jointwise_joint_{j:<6} {len(sweep['events']):<14} {len(push['events']):<12} {codes}")
PY
done
