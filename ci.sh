#!/usr/bin/env bash
# Every check and test of insideout. Installs what is missing (thumb targets, clippy/rustfmt, qemu-system-arm).
# CI (.ci/run) calls exactly this script.
set -euo pipefail
cd "$(dirname "$0")"

step() { printf '\n==> %s\n' "$*"; }

step "toolchain and tools"
installed_targets=$(rustup target list --installed)
for target in thumbv6m-none-eabi thumbv7em-none-eabihf; do
  grep -qx "$target" <<<"$installed_targets" || rustup target add "$target"
done
rustup component list --installed | grep -q '^clippy' || rustup component add clippy
rustup component list --installed | grep -q '^rustfmt' || rustup component add rustfmt
rustup component list --installed | grep -q '^llvm-tools' || rustup component add llvm-tools || true
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq qemu-system-arm >/dev/null
fi
qemu-system-arm --version | head -1

step "cargo fmt --check"
cargo fmt --all --check

step "clippy (workspace, host)"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "clippy (firmware, thumbv7em-none-eabihf)"
cargo clippy -p firmware-example --release --target thumbv7em-none-eabihf --locked -- -D warnings

step "estimator no_std builds"
cargo build -p estimator --release --locked --target thumbv6m-none-eabi
cargo build -p estimator --release --locked --target thumbv7em-none-eabihf
cargo build -p estimator --release --locked --target thumbv7em-none-eabihf --all-features

step "firmware build"
cargo build -p firmware-example --release --locked --target thumbv7em-none-eabihf

step "cargo test --workspace"
cargo test --workspace --locked

step "done"
echo "ci.sh: every check passed"
