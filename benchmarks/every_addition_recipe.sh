#!/usr/bin/env bash
# The "every addition, ds3000 + ds1000x6, lite8x4k.pth" recipe of docs/results.md,
# from nothing: the datasets, the vision adaptation, then the protocol. Each step is skipped
# when its output is there, and the protocol resumes its runs, so after a stop the same command
# goes on where it was (a rebuilt machine gives the same data and adaptation: docs/results.md).
#
#   benchmarks/every_addition_recipe.sh DIR [VARIANTS [SEEDS [FIRST_SEED]]]
#
# VARIANTS defaults to mtcm,lab,lab+tab,full and SEEDS to 5: the whole Table III; the protocol
# goes into DIR/protocol. Without full in VARIANTS, its five seeds are taken from the rows this
# repository holds at the same number of epochs (benchmarks/results/every-addition-lite8x4k-
# ds3000+ds1000x6-seeds0-4.csv at 2, ...-epochs3.csv at 3; FULL_ROWS=FILE names others), which
# `mtcm tables` gathers with the protocol's rows into DIR/table3 (checkpoints of those runs are
# not kept). About 2 hours before the first run here (2 cores), then 40 to 60
# minutes a run on two threads. Nothing else should run beside it (docs/model.md: memory and cores).
# JOBS=2 in the environment runs two runs at once, one thread each (1.37 x the runs an hour in
# benchmarks/bench_experiment_jobs.py; two workers of about 9 GB each on these 23 GB).
# OUT=NAME puts the protocol in DIR/NAME instead, beside the same data and adaptation.
# EPOCHS=N trains N epochs instead of the recipe's 2 (the cosine schedule stretches to N).
# SKIP=RUNS leaves those runs of the plan out (mtcm experiment --skip), so that on a rebuilt
# machine the runs still missing share one pool, for example
#   SKIP=mtcm:2,lab:2,mtcm:3,lab:3 JOBS=2 benchmarks/every_addition_recipe.sh DIR mtcm,lab,lab+tab 3 2
# The adaptation follows the CPU's float kernels: torch's CPU capability AVX2 gave lite8x4k.pth
# bcc1ed11ca5f84cf (the first encoder), AVX512 faa98a5ce591415a (the second; docs/results.md,
# "Reproducing the recipe"). A protocol tabled with full's held rows must share their encoder, so before it
# starts the recipe checks lite8x4k.pth against theirs (2 epochs: the first; 3: the second) and
# stops with exit status 3 where they differ. ENCODER=HASH16 names the encoder to expect
# instead (with FULL_ROWS, or for any protocol), ENCODER=any goes on whatever the file is.
# VISION=FILE takes FILE as lite8x4k.pth instead of adapting (an hour here), for example an
# encoder kept from an earlier rebuild. The encoder check applies to it as to an adapted one.
# KERNELS=avx2 caps torch's, oneDNN's and MKL's kernels at AVX2 (ATEN_CPU_CAPABILITY,
# ONEDNN_MAX_CPU_ISA, MKL_ENABLE_INSTRUCTIONS) for every step, so that an AVX512 machine adapts
# the first encoder as AVX2 machines do (measured); KERNELS=native leaves them as the CPU has
# them. The default is avx2, except where the encoder expected is the second, which only an
# AVX512 machine's own kernels give.
set -euo pipefail
dir=${1:?usage: every_addition_recipe.sh DIR [VARIANTS [SEEDS [FIRST_SEED]]]}
variants=${2:-mtcm,lab,lab+tab,full}
seeds=${3:-5}
first=${4:-0}
jobs=${JOBS:-1}
epochs=${EPOCHS:-2}
out=${OUT:-protocol}
table3=table3${OUT:+-$OUT}
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=$repo/.venv/bin
[ -x "$bin/mtcm" ] || bin=$(dirname "$(command -v mtcm)")  # an environment of one's own
# full's rows must share the protocol's epochs, or Table III would set 2 epochs against 3,
# and its encoder (held_encoder: the one all five of those rows were trained on)
first_encoder=bcc1ed11ca5f84cf second_encoder=faa98a5ce591415a  # AVX2's, AVX512's own
case $epochs in
  2) held=every-addition-lite8x4k-ds3000+ds1000x6-seeds0-4.csv held_encoder=$first_encoder ;;
  3) held=every-addition-lite8x4k-epochs3.csv held_encoder=$second_encoder ;;
  *) held= held_encoder= ;;
esac
full_rows=${FULL_ROWS:-${held:+$repo/benchmarks/results/$held}}
expect=${ENCODER:-}
if [[ ",$variants," != *,full,* && -z ${FULL_ROWS:-} ]]; then expect=${ENCODER:-$held_encoder}; fi
kernels=${KERNELS:-$([ "$expect" = $second_encoder ] && echo native || echo avx2)}
case $kernels in
  avx2) export ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2 MKL_ENABLE_INSTRUCTIONS=AVX2 ;;
  native) ;;
  *) echo "every_addition_recipe.sh: KERNELS=$kernels: not avx2 or native (avx2 caps torch's," \
       "oneDNN's and MKL's kernels at AVX2, which gives the first encoder on any x86 machine)" >&2
     exit 2 ;;
esac
vision=
if [ -n "${VISION:-}" ]; then  # resolved before the cd, and refused before any hour is spent
  vision=$(realpath -e -- "$VISION" 2>/dev/null) && [ -f "$vision" ] || {
    echo "every_addition_recipe.sh: VISION=$VISION: no such file (it names the encoder to take" \
      "as lite8x4k.pth instead of adapting one)" >&2; exit 2; }
fi
mkdir -p "$dir" && cd "$dir"
step() { echo "== $(date +%H:%M:%S) $*"; }
if [ ! -f ds3000/.done ]; then
  step "ds3000: 3,000 mixed scenes, seed 1, two instructions a target (~12 min)"
  rm -rf ds3000 && "$bin/scenegen" --scenes 3000 --layout mixed --seed 1 --out ds3000 \
    --instructions 2 --phrasing v1 && touch ds3000/.done
fi
if [ ! -f ds1000/.done ]; then
  step "ds1000: 1,000 mixed scenes, seed 0, one instruction a target (~3 min)"
  rm -rf ds1000 && "$bin/scenegen" --scenes 1000 --layout mixed --out ds1000 --instructions 1 --phrasing v1 \
    && touch ds1000/.done
fi
if [ ! -f ds1000x6/.done ]; then
  step "ds1000x6: ds1000's scenes, six instructions a target"
  rm -rf ds1000x6 && cp -r ds1000 ds1000x6 && rm ds1000x6/.done \
    && "$bin/scenegen" instruct ds1000x6 --per-target 6 --phrasing v1 && touch ds1000x6/.done
fi
if [[ ! -f lite8x4k.pth && -n $vision ]]; then
  step "lite8x4k.pth from $vision (VISION), no adaptation"
  cp -- "$vision" lite8x4k.pth.tmp && mv lite8x4k.pth.tmp lite8x4k.pth
fi
if [ ! -f lite8x4k.pth ]; then
  step "vision adaptation on ds3000 and ds1000 (~60-90 min)"
  "$bin/mtcm" adapt-vision ds3000 ds1000 --out lite8x4k.pth --from-block 8 --epochs 3
fi
got=$(sha256sum lite8x4k.pth | cut -c1-16)
cap=$("$bin/python" -c 'import torch; print(torch.backends.cpu.get_cpu_capability())' 2>/dev/null || echo unknown)
step "lite8x4k.pth is $got (kernels $kernels; torch's CPU capability here: $cap)"
if [[ -n $expect && $expect != any && $got != "$expect" ]]; then
  echo "every_addition_recipe.sh: lite8x4k.pth is $got, but the rows of full that this" \
    "protocol is tabled with were trained on $expect, so the table would set two encoders" \
    "side by side. The adaptation follows the CPU's float kernels (capability $cap here;" \
    "AVX2 gave $first_encoder, as KERNELS=avx2 does on AVX512, and AVX512's own kernels" \
    "$second_encoder): run where the adaptation gives $expect (KERNELS=native on an AVX512" \
    "machine for the second), or set ENCODER=any to go on anyway." >&2
  exit 3
fi
step "protocol: $variants, seeds $first.. ($seeds), $epochs epochs, into $out/"
"$bin/mtcm" experiment ds3000 ds1000x6 --out "$out" --variants "$variants" --seeds "$seeds" \
  --first-seed "$first" --delta-c 50 --epochs "$epochs" --embed-dim 256 --lr-schedule cosine --jobs "$jobs" \
  --landmark-relation 1 --landmark-attention 1 --negation-relation --kin-comparison 1 \
  --vision-weights lite8x4k.pth ${SKIP:+--skip "$SKIP"}
if [[ ",$variants," != *,full,* ]]; then
  if [ -n "$full_rows" ]; then
    step "Table III with full's rows from $full_rows: $table3/"
    "$bin/mtcm" tables "$out" "$full_rows" --out "$table3"
  else
    step "no rows of full at $epochs epochs in the repository (FULL_ROWS=FILE names some): no $table3/"
    table3=
  fi
else
  table3=  # the protocol's own tables.md holds full
fi
step "done: $out/tables.md${table3:+, $table3/tables.md}"
