#!/usr/bin/env bash
# Regenerates the representative closed-loop plots of this directory (README.md says what each is): trains the
# networks at seed 0 into out/, runs each closed loop for 20 s of angle-step-stiff-step and copies its plot here.
# Run from the repository root: docs/sweeps/closed-loop-sensors/plots/make.sh (about 10 min on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/../../../.."
plots=docs/sweeps/closed-loop-sensors/plots
bin=${INSIDEOUT_BIN:-target/release/insideout}
[ -x "$bin" ] || cargo build --release --locked -q -p insideout
for set in all bio motor-pos-vel all-motor; do
  [ -f "out/$set/model.postcard" ] || "$bin" train --set "$set" --seed 0 --out "out/$set" --quiet
done
for set in bio motor-pos-vel; do
  for preset in typical harsh; do
    [ "$set-$preset" = motor-pos-vel-harsh ] && continue
    [ -f "out/$set-$preset/model.postcard" ] || "$bin" train --set "$set" --sensors "$preset" --seed 0 --out "out/$set-$preset" --quiet
  done
done
run() { # name, then closed-loop arguments
  local name=$1; shift
  # A run that ends early exits 1 and still writes its plot (up to the end): that is a result here.
  { "$bin" closed-loop --movement angle-step-stiff-step --seconds 20 --out "out/cl-$name" "$@" 2>&1 || true; } |
    sed "s/^/$name: /"
  cp "out/cl-$name/closed_loop_angle_step_stiff_step.png" "$plots/$name-angle-step-stiff-step.png"
}
run all-load-cells --model out/all/model.postcard
run bio-load-cells --model out/bio/model.postcard
run motor-pos-vel-estimate-only --model out/motor-pos-vel/model.postcard
run all-motor-estimate-only --model out/all-motor/model.postcard
run bio-estimate-only --model out/bio/model.postcard --tensions model
run bio-typical-pd --model out/bio-typical/model.postcard --sensors typical --controller pd
run bio-typical-sliding-mode --model out/bio-typical/model.postcard --sensors typical --controller sliding-mode
run bio-typical-paper --model out/bio-typical/model.postcard --sensors typical
run bio-harsh-pd --model out/bio-harsh/model.postcard --sensors harsh --controller pd
run motor-pos-vel-typical-pd --model out/motor-pos-vel-typical/model.postcard --sensors typical --controller pd
