#!/usr/bin/env bash
# One benchmark run on this machine: our benches (`cargo bench --bench ops` and `--bench net`),
# then, given a Python with torch, numpy and scipy, the PyTorch/SciPy peers
# (benches/refbench/refbench.py, and emd_pairs.py for the dissimilar EMD pairs) with the same
# thread count, in the same sitting; then writes the
# measured section of benches/README.md (benches/report.py), ratios included.
#
#   benches/run.sh [--python PY] [--profile bench|dev] [--peers ffd,chamfer,emd,net] [--out DIR] [FILTER]
#
# --python    a Python with torch, numpy and scipy (see benches/refbench/README.md); without it
#             the peers are not run and the ratio column stays empty
# --profile   cargo profile of our benches (default bench, i.e. release; `dev` reuses the
#             dev build: dependencies at opt-level 3, this crate at 1)
# --peers     refbench subcommands to run (default all four)
# --out       where the raw results go (default $CARGO_TARGET_DIR/bench-run)
# FILTER      words our case names must all contain (as `cargo bench -- WORD...`)
# Threads: RAYON_NUM_THREADS if set, else the number of cores; the peers get the same count.
set -euo pipefail
cd "$(dirname "$0")/.."

python=""
profile="bench"
peers="ffd,chamfer,emd,net"
out="${CARGO_TARGET_DIR:-target}/bench-run"
filter=""
while [ $# -gt 0 ]; do
    case "$1" in
        --python) python="$2"; shift 2 ;;
        --profile) profile="$2"; shift 2 ;;
        --peers) peers="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        -h|--help) sed -n '2,/^set -e/p' "$0" | grep '^#'; exit 0 ;;
        -*) echo "unknown option $1" >&2; exit 2 ;;
        *) filter="$1"; shift ;;
    esac
done
if [ -n "$python" ] && ! "$python" -c "import torch, numpy, scipy" 2>/dev/null; then
    echo "$python cannot import torch, numpy and scipy (see benches/refbench/README.md)" >&2
    exit 2
fi

threads="${RAYON_NUM_THREADS:-$(nproc)}"
export RAYON_NUM_THREADS="$threads"
# wgpu (lavapipe) needs a runtime folder.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
mkdir -p "$out/refbench"
out="$(cd "$out" && pwd)"
export DEFORMNET_BENCH_JSON="$out/ours.jsonl"
rm -rf "$DEFORMNET_BENCH_JSON" "$out"/refbench/results_*.json "$out/emd_pairs"

cargo bench --locked --profile "$profile" --bench ops -- $filter
cargo bench --locked --profile "$profile" --bench net -- $filter
if [ -n "$python" ]; then
    # The dissimilar EMD pairs the ops bench wrote (none if FILTER left them out).
    if [ -d "$out/emd_pairs" ]; then
        "$python" benches/refbench/emd_pairs.py --pairs "$out/emd_pairs" --threads "$threads" --data "$out/refbench"
    fi
    for cmd in ${peers//,/ }; do
        "$python" benches/refbench/refbench.py "$cmd" --threads "$threads" --data "$out/refbench"
    done
fi
python3 benches/report.py --ours "$DEFORMNET_BENCH_JSON" --peers "$out/refbench" --readme benches/README.md --profile "$profile"
