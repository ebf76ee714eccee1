#!/usr/bin/env bash
# Coverage-guided fuzzing of the input paths with AFL++ through cargo-afl (README, "Input
# limits and fuzzing"); not part of the tests (CI replays the corpus and runs a short
# deterministic mutation test instead).
#
#   launch_scripts/fuzz.sh [TARGET|all [SECONDS]]     (default: all, 600 s per target)
#
# TARGET is one of scenario, poly, certify_input (fuzz/src/lib.rs). Seeds come from
# core/tests/fuzz_corpus/TARGET; findings go to target/afl/out/TARGET/default/{crashes,hangs}.
# A finding is a panic or abort, an input taking more than 1 s (-t 1000) or more than
# 500 MB (-m 500). Needs `cargo install cargo-afl` (it builds AFL++ on first use).
# `FUZZ_CMIN=1` also minimises each queue into target/afl/cmin/TARGET, to refresh the corpus.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
targets=("${1:-all}")
[ "${targets[0]}" = all ] && targets=(scenario poly certify_input)
seconds="${2:-600}"
export CARGO_TARGET_DIR="$ROOT/target/afl"
# No CPU pinning (a shared machine), no UI, no core_pattern requirement.
export AFL_NO_AFFINITY=1 AFL_NO_UI=1 AFL_SKIP_CPUFREQ=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1
(cd "$ROOT/fuzz" && cargo afl build --release)
for t in "${targets[@]}"; do
  out="$CARGO_TARGET_DIR/out/$t"
  # -i - resumes an earlier run of the same target.
  input="$ROOT/core/tests/fuzz_corpus/$t"
  [ -d "$out/default/queue" ] && input=-
  cargo afl fuzz -i "$input" -o "$out" -t 1000 -m 500 -V "$seconds" \
    -- "$CARGO_TARGET_DIR/release/$t" >"$out.log" 2>&1 || { tail -20 "$out.log"; exit 1; }
  stats="$out/default/fuzzer_stats"
  printf '%-14s %s execs in %s s, %s crashes, %s hangs, %s queue entries\n' "$t" \
    "$(awk '$1 == "execs_done" {print $3}' "$stats")" \
    "$(awk '$1 == "run_time" {print $3}' "$stats")" \
    "$(awk '$1 == "saved_crashes" {print $3}' "$stats")" \
    "$(awk '$1 == "saved_hangs" {print $3}' "$stats")" \
    "$(awk '$1 == "corpus_count" {print $3}' "$stats")"
  if [ "${FUZZ_CMIN:-0}" = 1 ]; then
    rm -rf "$CARGO_TARGET_DIR/cmin/$t"
    cargo afl cmin -i "$out/default/queue" -o "$CARGO_TARGET_DIR/cmin/$t" -t 1000 -m 500 \
      -- "$CARGO_TARGET_DIR/release/$t" >/dev/null
  fi
done
