#!/usr/bin/env bash
# Set up if needed, then run the benchmarks (they print figures and assert nothing):
# controller update cost, scoring throughput, lockstep rate against a bare rclpy ping-pong,
# real-time mode at h = 2 ms (late/missing commands, period jitter), and the study engine's
# runs/s against the scalar loop (issue 9).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup.sh"
# shellcheck disable=SC1091
source "$root/scripts/env.sh"
cd "$root"
python -m roofbolter_control.bench
python -m roofbolter_analysis.bench_scoring
python -m roofbolter_analysis.bench_graph all
python -m roofbolter_study.bench_compiled_loop
