#!/usr/bin/env bash
# Rerun a kept run dir on an emulated CPU model and compare its CSVs with the original's.
#
#   scripts/rerun-on-emulated-cpu.sh RUN_DIR [CPU_MODEL] [OUT_DIR]
#
# RUN_DIR is a finished run (config.yaml, scalars/); CPU_MODEL is one of `qemu-x86_64 -cpu help`
# (default Haswell-noTSX: AVX2 without AVX-512, so torch dispatches other kernels than on an
# AVX-512 host); OUT_DIR gets the rerun (default a fresh temporary folder). The rerun goes the
# README's "rerun exactly" route under qemu-user (Debian: apt-get install qemu-user). Every CSV
# outside scalars/time/ (wall-clock and CPU seconds) must be byte-identical; the script prints
# the first difference and exits 1 otherwise.
#
# Why qemu: a second CPU model is rarely at hand, and under user-mode emulation the CPUID that
# torch and MKL read to pick their kernels is the emulated model's. /proc/cpuinfo is still the
# host's, so meta.json's `cpu` records the host model; torch's dispatched capability differs.
# A run with `kernels: portable` in its config gets MKL_CBWR=COMPATIBLE and
# ATEN_CPU_CAPABILITY=default set here, so the entry point needs no restart (a restarted process
# would leave the emulator). Expect about 8x the native run's CPU time.
set -euo pipefail

run_dir=${1:?usage: $0 RUN_DIR [CPU_MODEL] [OUT_DIR]}
cpu_model=${2:-Haswell-noTSX}
out_dir=${3:-$(mktemp -d)}
python=${PYTHON:-.venv/bin/python}

[ -f "$run_dir/config.yaml" ] || { echo "RUN_DIR=$run_dir: expected a run dir with config.yaml" >&2; exit 2; }
run_dir=$(cd "$run_dir" && pwd)
command -v qemu-x86_64 >/dev/null || { echo "qemu-x86_64 not found: expected qemu-user (apt-get install qemu-user)" >&2; exit 2; }

if grep -q '^kernels: portable' "$run_dir/config.yaml"; then
  export MKL_CBWR=COMPATIBLE ATEN_CPU_CAPABILITY=default
fi
echo "rerunning $run_dir on an emulated $cpu_model into $out_dir"
qemu-x86_64 -cpu "$cpu_model" "$python" -m qdrl_torchrl.train --config-path "$run_dir" --config-name config \
  out_dir="$out_dir" progress=false 2> >(grep -v "TCG doesn't support" >&2)

rerun=$(find "$out_dir" -mindepth 2 -maxdepth 2 -name config.yaml -printf '%h\n' | head -n 1)
if diff -r -x time "$run_dir/scalars" "$rerun/scalars" > /dev/null; then
  n=$(find "$run_dir/scalars" -name '*.csv' -not -path '*/time/*' | wc -l)
  echo "identical: $n CSVs outside time/ (emulated $cpu_model)"
else
  diff -r -x time "$run_dir/scalars" "$rerun/scalars" | head -n 5
  echo "different: the rerun's CSVs part from the original's (emulated $cpu_model)"
  exit 1
fi
