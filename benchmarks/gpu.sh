#!/usr/bin/env bash
# tmill bench on a GPU: the paper's drum at N = 800 … 10^6 (drum scaled to equal fill), in under
# 10 minutes of wall time. It only calls `tmill bench --arch cuda` once per size, inside a time
# budget, and collects the JSON results into one table.
#
#   benchmarks/gpu.sh [OUT_DIR]            (default OUT_DIR: bench-gpu-<date>)
#
# Environment (all optional):
#   ARCH=cuda        Taichi backend (cuda; vulkan also works; cpu to try the script without a GPU)
#   SIZES="800 3200 12800 51200 204800 1000000"
#   BUDGET_S=540     total wall-time budget; a size that would run past it is cut (timeout) and
#                    reported as "not measured", so the script ends within ~9-10 minutes
#   STEPS=           steps per timed repeat (default: 2000 up to 51200 grains, 500 above)
#   REPEATS=5        timed repeats (median reported)
#   TMILL_CACHE=     where tmill bench caches prepared states (default ~/.cache/tmill)
#
# The first measurement of a size prepares its steady state (settle, then a quarter-turn spin-up;
# ~2e5-3e5 steps for the largest drums) and caches it; the timed steps start from that state, so a
# second run of this script measures at once. Compile and preparation times are excluded from the
# µs/step figures by tmill bench itself. On a machine without a usable GPU the script says so and
# exits with status 2; it installs nothing.
set -euo pipefail

ARCH=${ARCH:-cuda}
SIZES=${SIZES:-"800 3200 12800 51200 204800 1000000"}
BUDGET_S=${BUDGET_S:-540}
REPEATS=${REPEATS:-5}
OUT=${1:-bench-gpu-$(date +%Y%m%d-%H%M%S)}
TMILL=${TMILL:-tmill}
PY=${PYTHON:-python3}

if ! command -v "$TMILL" >/dev/null 2>&1; then
    echo "gpu.sh: '$TMILL' not found; install tmill (pip install -e .) or set TMILL" >&2
    exit 2
fi
if [ "$ARCH" = "cuda" ] && ! command -v nvidia-smi >/dev/null 2>&1; then
    echo "gpu.sh: no NVIDIA GPU here (nvidia-smi not found); nothing measured" >&2
    exit 2
fi
if [ "$ARCH" != "cpu" ]; then
    # Taichi falls back to the CPU silently when the backend is unusable; refuse that.
    if ! "$PY" - "$ARCH" <<'EOF' >/dev/null 2>&1
import sys
import taichi as ti
ti.init(arch=getattr(ti, sys.argv[1]), log_level=ti.ERROR)
sys.exit(0 if ti.lang.impl.current_cfg().arch != ti.cpu else 1)
EOF
    then
        echo "gpu.sh: Taichi cannot use --arch $ARCH on this machine; nothing measured" >&2
        exit 2
    fi
fi

mkdir -p "$OUT"
{
    echo "date: $(date -Iseconds)"
    echo "host: $(hostname)"
    echo "arch: $ARCH"
    command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
    "$PY" -c "import taichi; print('taichi', taichi.__version__)" 2>/dev/null || true
    git -C "$(dirname "$0")" rev-parse --short HEAD 2>/dev/null | sed 's/^/tmill commit: /' || true
} > "$OUT/machine.txt"
cat "$OUT/machine.txt"

start=$(date +%s)
for n in $SIZES; do
    elapsed=$(( $(date +%s) - start ))
    left=$(( BUDGET_S - elapsed ))
    if [ "$left" -lt 20 ]; then
        echo "N = $n: not measured (time budget of ${BUDGET_S} s used up)" | tee -a "$OUT/skipped.txt"
        continue
    fi
    steps=${STEPS:-$([ "$n" -le 51200 ] && echo 2000 || echo 500)}
    echo "N = $n: tmill bench --arch $ARCH --steps $steps --repeats $REPEATS (at most ${left} s) ..."
    if ! timeout "$left" "$TMILL" bench --arch "$ARCH" --sizes "$n" --steps "$steps" \
            --repeats "$REPEATS" --json "$OUT/bench-$n.json" > "$OUT/bench-$n.txt" 2>&1; then
        echo "N = $n: not measured (timed out or failed; see $OUT/bench-$n.txt)" | tee -a "$OUT/skipped.txt"
        continue
    fi
    tail -n 1 "$OUT/bench-$n.txt"
done

"$PY" - "$OUT" <<'EOF'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
rows = []
for p in sorted(out.glob("bench-*.json"), key=lambda p: int(p.stem.split("-")[1])):
    rows += json.loads(p.read_text())
lines = ["     N   D (cm)   µs/step (median)   ns per particle-step   particle-steps/s",
         "------  -------  -----------------  ---------------------  -----------------"]
for r in rows:
    lines.append(f"{r['n']:6d}  {r['diameter']:7.2f}  {r['us_per_step']:17.1f}  "
                 f"{1e3 * r['us_per_step'] / r['n']:21.3f}  {r['particle_steps_per_s']:17.3g}")
table = "\n".join(lines)
(out / "summary.txt").write_text(table + "\n")
print(table)
skipped = out / "skipped.txt"
if skipped.exists():
    print(skipped.read_text().strip())
EOF
echo "results in $OUT/ (summary.txt, bench-N.json, machine.txt)"
