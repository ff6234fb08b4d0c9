#!/usr/bin/env bash
# rumbo's fuzz targets (fuzz/, a cargo-fuzz crate; issue #9).
#
#   scripts/fuzz.sh smoke [SECONDS]     CI: build every target, replay its whole corpus
#                                       (fuzz/corpus/<target>) and fuzz SECONDS more
#                                       (default 20) per target; new inputs go to a
#                                       temporary directory, the corpus is not changed.
#   scripts/fuzz.sh run TARGET [SECONDS] a long run (default 600 s) that grows
#                                       fuzz/corpus/TARGET; then `cmin` it.
#   scripts/fuzz.sh cmin TARGET          minimise fuzz/corpus/TARGET in place.
#   scripts/fuzz.sh replay TARGET FILE…  run the target on inputs (RUMBO_FUZZ_DEBUG=1 prints
#                                       the decoded request).
#   scripts/fuzz.sh list                 the targets.
#
# Toolchain: `run` and `cmin` use nightly with AddressSanitizer when a nightly toolchain is
# installed; otherwise, and always for `smoke`, the default (stable) toolchain with
# RUSTC_BOOTSTRAP=1 and no sanitizer (libFuzzer's coverage instrumentation is a stable -C
# flag; the targets are safe Rust). cargo-fuzz is installed with `cargo install --locked`
# when missing. A crash leaves its input in fuzz/artifacts/<target>/ and fails the script.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
fuzz="$root/fuzz"
triple=$(rustc -vV | sed -n 's/^host: //p')
targets=(map_plan arcos_decode trajectory_request natnet_decode gridmap_load)

ensure_cargo_fuzz() {
  if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "fuzz: installing cargo-fuzz" >&2
    nice -n 19 cargo install --locked cargo-fuzz
  fi
}

# Builds the targets; sets $bin_dir. $1: "smoke" or "long".
build() {
  ensure_cargo_fuzz
  local args=(build --fuzz-dir "$fuzz" --release --debug-assertions)
  if [ "$1" = long ] && rustup run nightly rustc --version >/dev/null 2>&1; then
    (cd "$fuzz" && nice -n 19 cargo +nightly fuzz "${args[@]}" "${@:2}")
  else
    (cd "$fuzz" && RUSTC_BOOTSTRAP=1 nice -n 19 cargo fuzz "${args[@]}" --sanitizer none \
      --codegen-units 16 "${@:2}")
  fi
  bin_dir="${CARGO_TARGET_DIR:-$fuzz/target}/$triple/release"
}

# libFuzzer options shared by every run: inputs up to 4 KiB, 10 s per input, 2 GiB.
opts=(-max_len=4096 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1)

case "${1:-}" in
  list)
    printf '%s\n' "${targets[@]}"
    ;;
  smoke)
    seconds=${2:-20}
    build smoke
    scratch=$(mktemp -d)
    trap 'rm -rf "$scratch"' EXIT
    for t in "${targets[@]}"; do
      mkdir -p "$scratch/$t" "$fuzz/artifacts/$t" "$fuzz/corpus/$t"
      echo "== fuzz smoke: $t ($(find "$fuzz/corpus/$t" -type f | wc -l) corpus inputs, then ${seconds}s)"
      # The first directory receives new inputs; the corpus is only read.
      if ! nice -n 19 "$bin_dir/$t" "${opts[@]}" -max_total_time="$seconds" \
        -artifact_prefix="$fuzz/artifacts/$t/" "$scratch/$t" "$fuzz/corpus/$t" \
        >"$scratch/$t.log" 2>&1; then
        tail -n 60 "$scratch/$t.log" >&2
        echo "fuzz smoke: $t failed; its input is in fuzz/artifacts/$t/" >&2
        exit 1
      fi
      grep -E '^(#[0-9]+ +DONE|stat::(number_of_executed_units|average_exec_per_sec|new_units_added))' \
        "$scratch/$t.log" || true
    done
    ;;
  run)
    t=${2:?target}
    seconds=${3:-600}
    build long "$t"
    mkdir -p "$fuzz/corpus/$t" "$fuzz/artifacts/$t"
    nice -n 19 "$bin_dir/$t" "${opts[@]}" -max_total_time="$seconds" \
      -artifact_prefix="$fuzz/artifacts/$t/" "$fuzz/corpus/$t"
    ;;
  cmin)
    t=${2:?target}
    ensure_cargo_fuzz
    if rustup run nightly rustc --version >/dev/null 2>&1; then tc=(+nightly); flags=(); else tc=(); flags=(--sanitizer none); fi
    (cd "$fuzz" && RUSTC_BOOTSTRAP=1 nice -n 19 cargo "${tc[@]}" fuzz cmin --fuzz-dir "$fuzz" \
      --release --debug-assertions "${flags[@]}" "$t" "$fuzz/corpus/$t" -- -max_len=4096 -timeout=10 -rss_limit_mb=2048)
    ;;
  replay)
    t=${2:?target}
    shift 2
    build smoke "$t"
    "$bin_dir/$t" -rss_limit_mb=2048 "$@"
    ;;
  *)
    sed -n '2,20p' "$0" >&2
    exit 2
    ;;
esac
