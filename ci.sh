#!/usr/bin/env bash
# Every check and test of insideout. Installs what is missing (thumb targets, clippy/rustfmt, qemu-system-arm).
# CI (.ci/run) calls exactly this script.
set -euo pipefail
cd "$(dirname "$0")"

step() { printf '\n==> %s\n' "$*"; }

step "toolchain and tools"
installed_targets=$(rustup target list --installed)
for target in thumbv6m-none-eabi thumbv7em-none-eabihf thumbv8m.main-none-eabihf; do
  grep -qx "$target" <<<"$installed_targets" || rustup target add "$target"
done
rustup component list --installed | grep -q '^clippy' || rustup component add clippy
rustup component list --installed | grep -q '^rustfmt' || rustup component add rustfmt
rustup component list --installed | grep -q '^llvm-tools' || rustup component add llvm-tools || true
# System packages: QEMU for the firmware, the Arm GNU toolchain for the C export's Cortex-M4F build, python3-venv
# for the Python package (the plots need none: their font is embedded).
missing=()
command -v qemu-system-arm >/dev/null 2>&1 || missing+=(qemu-system-arm)
command -v arm-none-eabi-gcc >/dev/null 2>&1 || missing+=(gcc-arm-none-eabi)
command -v python3 >/dev/null 2>&1 || missing+=(python3)
python3 -c 'import venv, ensurepip' >/dev/null 2>&1 || missing+=(python3-venv)
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${missing[@]}" >/dev/null
fi
qemu-system-arm --version | head -1
arm-none-eabi-gcc --version | head -1

step "cargo fmt --check"
cargo fmt --all --check
# The fuzz targets are a workspace of their own (built by cargo-fuzz on nightly); their formatting is checked here,
# their corpora are replayed on stable by `cargo test` (tests/tests/fuzz_replay.rs).
cargo fmt --check --manifest-path tests/fuzz/Cargo.toml

step "clippy (workspace, host)"
cargo clippy --workspace --all-targets --locked -- -D warnings


# The firmware boards: "crate target QEMU-machine" ("-" for a board QEMU has no model of; firmware-example/README.md).
firmware_boards=(
  "board-mps2-an386 thumbv7em-none-eabihf mps2-an386"
  "board-mps2-an505 thumbv8m.main-none-eabihf mps2-an505"
  "board-microbit thumbv6m-none-eabi microbit"
  "board-netduinoplus2 thumbv7em-none-eabihf netduinoplus2"
  "board-stm32g431 thumbv7em-none-eabihf -"
)

step "clippy (firmware core and every board, on its target)"
for board in "${firmware_boards[@]}"; do
  read -r crate target _ <<<"$board"
  cargo clippy -p "$crate" --profile firmware --target "$target" --locked -- -D warnings
done
cargo clippy -p board-mps2-an386 --profile firmware --target thumbv7em-none-eabihf --locked --no-default-features \
  --features defmt -- -D warnings
# Signed updates (firmware-example/README.md, "Signed updates"): the builds here trust RFC 8032's first test key, a
# published test vector that nobody may sign a real model with.
# Given per command: on the host the variable would make the tests' firmware core trust that key.
ci_update_key=d75a980182b10ab7d54bfed3c964073a0ee172f3daa62325af021a68f707511a
INSIDEOUT_UPDATE_KEYS="$ci_update_key" cargo clippy -p board-mps2-an386 --profile firmware --target thumbv7em-none-eabihf --locked \
  --features signed-updates -- -D warnings

step "estimator and insideout-control no_std builds"
cargo build -p estimator --release --locked --target thumbv6m-none-eabi
cargo build -p estimator --release --locked --target thumbv6m-none-eabi --all-features
cargo build -p estimator --release --locked --target thumbv7em-none-eabihf
cargo build -p estimator --release --locked --target thumbv7em-none-eabihf --all-features
# The controllers the firmware runs (every board builds them too; here on their own, f32 and f64 alike).
cargo build -p insideout-control --release --locked --target thumbv6m-none-eabi
cargo build -p insideout-control --release --locked --target thumbv7em-none-eabihf

step "estimator: decode + estimate link without any panic path (thumbv7em size probe)"
probe="${CARGO_TARGET_DIR:-estimator/size-probe/target}/thumbv7em-none-eabihf/release/estimator-size-probe"
llvm_bin="$(rustc --print sysroot)/lib/rustlib/$(rustc -vV | sed -n 's/^host: //p')/bin"
# decode by value, decode_into (what a firmware does).
for probe_features in "" "in-place"; do
  cargo build --release --locked --manifest-path estimator/size-probe/Cargo.toml --target thumbv7em-none-eabihf \
    --features "$probe_features"
  if [ -x "$llvm_bin/llvm-nm" ]; then
    if "$llvm_bin/llvm-nm" -C "$probe" | grep -i panic; then echo "panic machinery linked" >&2; exit 1; fi
    echo "size probe, features: ${probe_features:-(none: decode by value)}"
    "$llvm_bin/llvm-size" -A "$probe" | grep -E '^\.(text|rodata|golden_blob|probe_model)'
  fi
done

step "firmware builds (the HIL harness's target directory, so that its own builds find them done)"
# The HIL harness (tests/src/lib.rs, `Firmware::build`) builds every variant it runs itself, into
# target/hil-firmware, and checks each firmware's boot status against the variant it needs: the order of these
# steps does not matter. Building here first only shares the work.
hil_target_dir="${CARGO_TARGET_DIR:-$PWD/target}/hil-firmware"
llvm_size="$(rustc --print sysroot)/lib/rustlib/$(rustc -vV | sed -n 's/^host: //p')/bin/llvm-size"
llvm_nm="$(dirname "$llvm_size")/llvm-nm"
size_rows=()
# Flash (vector table + text + rodata + data) and RAM (data + bss) of a firmware ELF, in bytes.
flash_and_ram() {
  "$llvm_size" -A "$1" | awk '
    /^\.(vector_table|text|rodata|data) / { flash += $2 }
    /^\.(data|bss|uninit) / { ram += $2 }
    END { print flash, ram }'
}
# No formatting machinery in any image (panic messages and Display impls would pull in 2+ KiB of it).
no_fmt_linked() {
  if "$llvm_nm" -C "$1" | grep 'core::fmt'; then
    echo "$(basename "$1") (features: $2): core::fmt is linked" >&2
    exit 1
  fi
}
for board in "${firmware_boards[@]}"; do
  read -r crate target _ <<<"$board"
  for features in semihosting ""; do
    CARGO_TARGET_DIR="$hil_target_dir" cargo build -q -p "$crate" --profile firmware --target "$target" --locked \
      --no-default-features --features "$features"
    # Every binary of the board crate (board-mps2-an386 has the one-loop firmware and the RTIC control firmware).
    for elf in "$hil_target_dir/$target/firmware/$crate" "$hil_target_dir/$target/firmware/$crate"-*; do
      [ -f "$elf" ] && [ -x "$elf" ] || continue
      no_fmt_linked "$elf" "${features:-none}"
      read -r flash ram < <(flash_and_ram "$elf")
      name=$(basename "$elf")
      # The budgets of a real board's build (no semihosting): the M4F firmware with its control task and the
      # controller in 32 KiB, the M0's in 36 KiB (firmware-example/README.md, Sizes).
      if ! grep -q semihosting <<<"$features"; then
        budget=0
        case "$name" in
          board-mps2-an386*) budget=32768 ;;
          board-microbit) budget=36864 ;;
        esac
        if [ "$budget" -gt 0 ] && [ "$flash" -gt "$budget" ]; then
          echo "$name (features: ${features:-none}): $flash B of flash, over its $budget B budget" >&2
          exit 1
        fi
      fi
      size_rows+=("$(printf '%-23s %-26s %-22s %7s %6s' "${name#board-}" "$target" "${features:-(none)}" "$flash" "$ram")")
    done
  done
done

# Signed updates on every board whose firmware region takes the verifier (netduinoplus2's 48 KiB does not; README).
for board in "${firmware_boards[@]}"; do
  read -r crate target _ <<<"$board"
  [ "$crate" = board-netduinoplus2 ] && continue
  INSIDEOUT_UPDATE_KEYS="$ci_update_key" CARGO_TARGET_DIR="$hil_target_dir" cargo build -q -p "$crate" \
    --profile firmware --target "$target" --locked --no-default-features --features signed-updates
  for elf in "$hil_target_dir/$target/firmware/$crate" "$hil_target_dir/$target/firmware/$crate"-*; do
    [ -f "$elf" ] && [ -x "$elf" ] || continue
    no_fmt_linked "$elf" signed-updates
    read -r flash ram < <(flash_and_ram "$elf")
    name=$(basename "$elf")
    size_rows+=("$(printf '%-23s %-26s %-22s %7s %6s' "${name#board-}" "$target" signed-updates "$flash" "$ram")")
  done
done

# The defmt logging feature (RTT through a probe) builds on an M4F and the M0 board (QEMU cannot read RTT).
for board in "board-mps2-an386 thumbv7em-none-eabihf" "board-microbit thumbv6m-none-eabi"; do
  read -r crate target <<<"$board"
  CARGO_TARGET_DIR="$hil_target_dir" cargo build -q -p "$crate" --profile firmware --target "$target" --locked \
    --no-default-features --features defmt
done

step "firmware sizes (flash = vector table + text + rodata + data; RAM = data + bss, the stack comes on top)"
printf '%-23s %-26s %-22s %7s %6s\n' firmware target features flash_B ram_B
printf '%s\n' "${size_rows[@]}"

step "firmware self-test under QEMU, every QEMU board (erased blob region; exit code 0 expected)"
for board in "${firmware_boards[@]}"; do
  read -r crate target machine <<<"$board"
  [ "$machine" = - ] && continue
  CARGO_TARGET_DIR="$hil_target_dir" cargo build -q -p "$crate" --profile firmware --target "$target" --locked
  echo "--- $machine"
  timeout 60 qemu-system-arm -machine "$machine" -display none -monitor none -serial null -icount shift=3 \
    -semihosting-config enable=on,target=native,arg=firmware-example,arg=self-test \
    -kernel "$hil_target_dir/$target/firmware/$crate"
done

step "cargo test --workspace (includes the hil tests: the mps2-an386 firmware under QEMU; the C export on the host and on four Cortex-M cores; one blob through every path), pkg-config hidden"
# Nothing in the workspace may need a system library found through pkg-config (the plots embed their font).
# Every build evaluates the network with the one tanh (estimator::math::tanh), so the firmware, the exported C and
# the C library are compared with this very test build, bit for bit (tests/tests/every_path.rs lists the paths).
PKG_CONFIG_PATH=/nonexistent PKG_CONFIG_LIBDIR=/nonexistent cargo test --workspace --locked

step "plots: the main job without pkg-config or installed fonts, its PNGs' text checked"
INSIDEOUT_BIN="${CARGO_TARGET_DIR:-$PWD/target}/debug/insideout" \
  PLOT_TEXT_CHECK_BIN="${CARGO_TARGET_DIR:-$PWD/target}/debug/examples/plot_text_check" \
  trainer/cli/check-no-system-fonts.sh

step "HIL suite on the other QEMU boards (estimates and the controller's torques bit for bit, filter, malformed frames; updates where QEMU models flash)"
# The controller in closed loop (hil_control): all three controllers for 2 s a movement on mps2-an386 (cargo test
# --workspace, above); PD for 1 s a movement on the other boards, to keep within ./ci.sh's time.
export INSIDEOUT_HIL_CONTROLLERS=pd INSIDEOUT_HIL_CONTROL_SECONDS=1
for board in mps2-an505 microbit; do
  echo "--- $board"
  INSIDEOUT_HIL_BOARD="$board" cargo test -p insideout-tests --test hil --test hil_update --test hil_control --locked
done
# netduinoplus2: QEMU models neither its flash controller nor CPU writes to flash (ROM), so no update test runs.
echo "--- netduinoplus2"
INSIDEOUT_HIL_BOARD=netduinoplus2 cargo test -p insideout-tests --test hil --test hil_control --locked

step "HIL suite on the RTIC control firmware (mps2-an386: the 1 kHz control task estimates and controls, the link at a lower priority)"
INSIDEOUT_HIL_CONTROL=1 INSIDEOUT_HIL_CONTROL_SECONDS=2 cargo test -p insideout-tests --test hil --test hil_update \
  --test hil_faults --test hil_control --locked
unset INSIDEOUT_HIL_CONTROLLERS INSIDEOUT_HIL_CONTROL_SECONDS

step "signed updates on mps2-an386: every update test (the power cut included) on the firmware built with signed-updates, every blob signed (hil_signed ran in cargo test)"
INSIDEOUT_HIL_SIGNED=1 cargo test -p insideout-tests --test hil_update --locked

step "C export: the golden 6-15-1 network's C estimator for Cortex-M4F (arm-none-eabi-gcc, warnings are errors)"
c_export_dir="$(mktemp -d)"
# golden-v2: the golden network behind its input low-pass, so the filter is compiled (and checked for FMA) too.
cargo run -q -p insideout --locked -- export estimator/tests/fixtures/golden-v2.blob --format c \
  --out "$c_export_dir/insideout_estimator.h"
cat >"$c_export_dir/probe.c" <<'EOF_PROBE'
#include "insideout_estimator.h"
int probe_estimate(float inputs[INSIDEOUT_INPUTS], float *joint_angle_rad, int *extrapolating);
int probe_estimate(float inputs[INSIDEOUT_INPUTS], float *joint_angle_rad, int *extrapolating)
{
    static insideout_input_filter_t filter;
    insideout_filter_inputs(&filter, inputs);
    return insideout_estimate(inputs, joint_angle_rad, extrapolating);
}
EOF_PROBE
arm-none-eabi-gcc -std=c99 -Wall -Wextra -Werror -O2 -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 \
  -ffp-contract=off -ffreestanding -c "$c_export_dir/probe.c" -o "$c_export_dir/probe.o"
# A fused multiply-add (VFMA/VFMS/VFNMA/VFNMS) would change the bits; -ffp-contract=off must leave none.
if arm-none-eabi-objdump -d "$c_export_dir/probe.o" | grep -E '\bvfn?m[as]'; then
  echo "fused multiply-add in the C estimator" >&2
  exit 1
fi
echo "C estimator, 6-15-1, Cortex-M4F -O2 (.text: input filter + estimate + tanh; .rodata: the weights and scaling):"
arm-none-eabi-size -A "$c_export_dir/probe.o" | grep -E '^(section|\.text|\.rodata) '
rm -rf "$c_export_dir"

step "Python package: fmt and clippy (trainer/python, its own workspace)"
cargo fmt --check --manifest-path trainer/python/Cargo.toml
cargo clippy --manifest-path trainer/python/Cargo.toml --all-targets --locked -- -D warnings

step "Python package: the documented install (pip install ./trainer/python) in a fresh venv, then pytest"
py_venv="$PWD/target/python-ci-venv"
rm -rf "$py_venv"
python3 -m venv "$py_venv"
"$py_venv/bin/python" -m pip install -q --upgrade pip
"$py_venv/bin/python" -m pip install -q ./trainer/python pytest
# The suite compares the package with the command line (built by `cargo test --workspace` above).
(cd /tmp && "$py_venv/bin/python" -c 'import insideout; print("insideout", insideout.__version__, "from", insideout.__file__)')
INSIDEOUT_BIN="${CARGO_TARGET_DIR:-$PWD/target}/debug/insideout" \
  "$py_venv/bin/python" -m pytest -q -p no:cacheprovider trainer/python/tests

step "done"
echo "ci.sh: every check passed"
