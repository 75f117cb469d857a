#!/usr/bin/env bash
# Run every fuzz target for SECONDS each (default 10) with libFuzzer, from the seeds and the corpus
# found so far, and print how many inputs each ran. Exits non-zero on the first crash, whose input
# libFuzzer leaves in fuzz/artifacts/<target>/ (copy it to fuzz/regressions/<target>/: it becomes a
# regression test). Needs the nightly toolchain; installs cargo-fuzz if it is missing.
#
#   fuzz/run.sh [SECONDS] [TARGET...]
set -euo pipefail
cd "$(dirname "$0")"
seconds="${1:-10}"
shift || true

if ! cargo fuzz --version > /dev/null 2>&1; then
  root="${HRC_TOOLS:-$HOME/.cargo}"
  export PATH="$root/bin:$PATH"
  if ! cargo fuzz --version > /dev/null 2>&1; then
    echo "installing cargo-fuzz into $root"
    cargo install cargo-fuzz --locked --root "$root"
  fi
fi

targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  mapfile -t targets < <(cargo fuzz list)
fi

# No sanitizer: the code is safe Rust, and ASan would halve the executions; overflow checks and
# debug assertions stay on. A CARGO_TARGET_DIR (CI's cache) gets a folder of its own.
flags=(--sanitizer none --debug-assertions)
if [ -n "${CARGO_TARGET_DIR:-}" ]; then
  flags+=(--target-dir "$CARGO_TARGET_DIR/fuzz")
  unset CARGO_TARGET_DIR
fi
# Build every target at once, then run each.
cargo +nightly fuzz build "${flags[@]}"

printf '%-20s %12s %10s %8s\n' target executions exec/s corpus
for t in "${targets[@]}"; do
  mkdir -p "corpus/$t"
  seeds=()
  [ -d "seeds/$t" ] && seeds+=("seeds/$t")
  [ -d "regressions/$t" ] && seeds+=("regressions/$t")
  log="$(mktemp)"
  if ! cargo +nightly fuzz run "${flags[@]}" "$t" "corpus/$t" "${seeds[@]}" -- \
      -max_total_time="$seconds" -rss_limit_mb=2048 -print_final_stats=1 > "$log" 2>&1; then
    cat "$log"
    echo "fuzz target $t crashed: its input is in fuzz/artifacts/$t/"
    exit 1
  fi
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log")
  printf '%-20s %12s %10s %8s\n' "$t" "${runs:-?}" "${rate:-?}" "$(ls "corpus/$t" | wc -l)"
  rm -f "$log"
done
