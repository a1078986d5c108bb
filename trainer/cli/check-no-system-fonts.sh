#!/usr/bin/env bash
# The plots need no system library and no installed font: no crate of the default `insideout` build links one, and
# the main job, built and run with pkg-config and every font directory hidden, writes PNGs whose x-axis titles are
# drawn (the embedded DejaVu Sans, trainer/cli/assets/fonts). Called by ./ci.sh; about 5 s on a warm build.
set -euo pipefail
cd "$(dirname "$0")/../.."

# Crates that link a system library (`*-sys`) or look fonts up on the system.
linking=$(cargo tree --locked -p insideout -e normal,build --prefix none --format '{p}' | sed 's/ (.*//' | sort -u |
  grep -i -E -- '-sys$|font|freetype|expat|pkg-config' || true)
if [ -n "$linking" ]; then
  printf 'insideout depends on crates that link system libraries or find system fonts:\n%s\n' "$linking" >&2
  exit 1
fi

out=$(mktemp -d)
home=$(mktemp -d)
trap 'rm -rf "$out" "$home"' EXIT
# cargo and rustup find their homes through HOME unless told: keep them, hide the rest of HOME (~/.fonts,
# ~/.local/share/fonts, ~/.config/fontconfig).
export CARGO_HOME="${CARGO_HOME:-$HOME/.cargo}" RUSTUP_HOME="${RUSTUP_HOME:-$HOME/.rustup}"
no_system_fonts=(env PKG_CONFIG_PATH=/nonexistent PKG_CONFIG_LIBDIR=/nonexistent PKG_CONFIG_SYSROOT_DIR=/nonexistent
  FONTCONFIG_FILE=/dev/null FONTCONFIG_PATH=/nonexistent XDG_DATA_HOME=/nonexistent XDG_DATA_DIRS=/nonexistent
  XDG_CONFIG_HOME=/nonexistent HOME="$home")

# The main job (`train` is the job without a subcommand), shortened to 5 s of babbling and 20 epochs: it writes
# the training curve and the four movement plots.
# ./ci.sh passes the binaries its `cargo test --workspace` built (with pkg-config hidden too) as INSIDEOUT_BIN and
# PLOT_TEXT_CHECK_BIN; run alone, the script builds them.
if [ -n "${INSIDEOUT_BIN:-}" ]; then
  main_job=("$INSIDEOUT_BIN")
else
  main_job=(cargo run --release --locked -q -p insideout --)
fi
"${no_system_fonts[@]}" "${main_job[@]}" train --babble-seconds 5 --epochs 20 --out "$out" --quiet
[ -f "$out/training_curve.png" ] || { echo "the main job wrote no training_curve.png" >&2; exit 1; }
if [ -n "${PLOT_TEXT_CHECK_BIN:-}" ]; then
  "$PLOT_TEXT_CHECK_BIN" "$out"/*.png
else
  cargo run --release --locked -q -p insideout --example plot_text_check -- "$out"/*.png
fi
echo "plots: text drawn with the embedded font, no system library or font used"
