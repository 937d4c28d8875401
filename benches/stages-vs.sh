#!/usr/bin/env bash
# Two builds' CPU stage costs side by side: `granular bench stages` of OLD and NEW in turn,
# ROUNDS times each (alternating, so both see the same machine), CPU rows only (no Vulkan driver
# is offered), pinned to CPUS; then per row the least and the median of the runs' medians, in
# ns per particle.
#   benches/stages-vs.sh /tmp/granular-old target/release/granular
#   ROUNDS=4 THREADS=2 CPUS=0,1 NS=100000 benches/stages-vs.sh OLD NEW
set -euo pipefail
old=${1:?usage: stages-vs.sh OLD_BINARY NEW_BINARY}
new=${2:?usage: stages-vs.sh OLD_BINARY NEW_BINARY}
out=$(mktemp)
for _ in $(seq 1 "${ROUNDS:-6}"); do
  for b in old new; do
    bin=$old
    [ "$b" = new ] && bin=$new
    VK_ICD_FILENAMES=/dev/null taskset -c "${CPUS:-0}" "$bin" bench stages \
      --n "${NS:-10000,100000,500000}" --threads "${THREADS:-1}" --json 2>/dev/null |
      sed "s/^/$b /" >>"$out"
  done
done
python3 - "$out" <<'PY'
import collections, json, statistics, sys
d = collections.defaultdict(list)
for line in open(sys.argv[1]):
    build, row = line.split(" ", 1)
    r = json.loads(row)
    d[(r["n"], r["stage"], build)].append(r["ms"] * 1e6 / r["n"])
print(f"{'n':>8} {'stage':>9}   old: least  median   new: least  median  (ns per particle)")
for n, stage in sorted({(n, s) for n, s, _ in d}):
    cells = []
    for b in ("old", "new"):
        x = d.get((n, stage, b))
        cells.append(f"{min(x):11.2f} {statistics.median(x):7.2f}" if x else f"{'-':>11} {'-':>7}")
    print(f"{n:>8} {stage:>9}   {cells[0]}   {cells[1]}")
PY
rm -f "$out"
