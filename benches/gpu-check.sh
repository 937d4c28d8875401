#!/usr/bin/env bash
# GPU check for a machine with an NVIDIA GPU (or any hardware adapter): build, run the GPU/CPU
# parity tests with GRANULAR_REQUIRE_GPU=1 (so a missing adapter fails instead of skipping), then
# the stage benchmark, and print a short table last. Budget: under 8 minutes (release build ~3-4
# min on 16 cores from a cold cache, tests < 1 min, benchmark ~1-2 min).
# Usage: benches/gpu-check.sh   (sizes: stages::bench::DEFAULT_NS = 1e4, 1e5, 5e5, 2e6)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-$(mktemp -d)}"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}" # silences Mesa's WSI warning on headless hosts
start=$(date +%s)

echo "== adapters"
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv || true

echo "== build (release)"
cargo build --release --all-targets 2>&1 | tail -n 3

echo "== parity tests (GRANULAR_REQUIRE_GPU=1, hardware adapter only)"
GRANULAR_REQUIRE_GPU=1 GRANULAR_GPU_HARDWARE=1 timeout 180 cargo test --release --test gpu_stages -- --nocapture \
    2>&1 | tee "$OUT/tests.log" | grep -E '^test |test result|worst|max \||adapter [0-9]|stages would'

echo "== gpu-info"
timeout 60 cargo run --release -q -- gpu-info | tee "$OUT/gpu-info.txt" || echo "(gpu-info failed)"

echo "== stage benchmark"
timeout 240 cargo run --release -q -- bench stages --json > "$OUT/bench.jsonl"

echo "total $(( $(date +%s) - start )) s; logs in $OUT"
python3 - "$OUT/bench.jsonl" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.startswith("{")]
ns = sorted({r["n"] for r in rows})
cols = []
for r in rows:
    key = (r["backend"], r["threads"], r.get("transfers", True))
    if key not in cols:
        cols.append(key)
def name(k):
    b, t, tr = k
    return f"cpu {t}t" if b == "cpu" else ("gpu+xfer" if tr else "gpu resident")
for n in ns:
    print(f"\nN = {n}  (ms per call)")
    stages = []
    for r in rows:
        if r["n"] == n and r["stage"] not in stages:
            stages.append(r["stage"])
    print(f"{'stage':10s}" + "".join(f"{name(k):>14s}" for k in cols))
    for s in stages:
        line = f"{s:10s}"
        for k in cols:
            v = [r["ms"] for r in rows if r["n"] == n and r["stage"] == s
                 and (r["backend"], r["threads"], r.get("transfers", True)) == k]
            line += f"{v[0]:14.3f}" if v else f"{'-':>14s}"
        print(line)
PY
