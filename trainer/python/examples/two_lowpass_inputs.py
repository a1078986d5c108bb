#!/usr/bin/env python3
"""Input memory beyond one low-pass: the bio-inspired signals through two low-passes of different time constants,
as a 12-input network, under real sensors.

    python3 trainer/python/examples/two_lowpass_inputs.py [--sensors typical] [--seeds 0,1,2]
        [--pairs-ms 1.5:5,2:6,1.5:10] [--hidden 15]

A measurement, not a recipe: the blob format has one low-pass per network, so this trains the 12-input
"all-available" network shape on other columns. Each bio-inspired input (x3, dx3, x5, dx5, fT1, fT2) goes into
the network twice, through a causal first-order low-pass of time constant tau1 and one of tau2 (f32, as
`estimator::InputLowPass` computes it; the first sample starts both), so the network can weigh a fast and a slow
copy of every signal and undo part of the lag. Babbling and the four test movements are measured by the same
sensor preset (movement seed 0) and filtered the same way. Prints the mean MAE over the movements per seed and the
mean over the seeds, in degrees.
"""

import argparse
import math

import numpy as np

import insideout

DT_S = 1e-3


def lowpass(x, tau_ms):
    alpha = np.float32(-math.expm1(-DT_S / (tau_ms * 1e-3)))
    x = np.asarray(x, dtype=np.float32)
    y = np.empty_like(x)
    acc = x[0]
    for n, v in enumerate(x):
        acc = np.float32(acc + alpha * (v - acc))
        y[n] = acc
    return y.astype(np.float64)


def columns(signals, names, taus):
    return [lowpass(signals[c], tau) for tau in taus for c in names]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sensors", default="typical")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--pairs-ms", default="1.5:5,2:6,1.5:10")
    parser.add_argument("--hidden", type=int, default=15)
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    pairs = [tuple(float(t) for t in p.split(":")) for p in args.pairs_ms.split(",")]
    bio = insideout.train(set="bio", seconds=1.0, seed=0, epochs=1).inputs
    slots = insideout.train(set="all", seconds=1.0, seed=0, epochs=1).inputs
    print(f"sensors {args.sensors}, seeds {seeds}, H = {args.hidden}; mean MAE over the four movements, degrees")
    for taus in pairs:
        per_seed = []
        for seed in seeds:
            babble = insideout.simulate_babble(15.0, seed, sensors=args.sensors)
            data = {"time_s": babble["time_s"], "joint_angle_rad": babble["joint_angle_rad"]}
            data.update(zip(slots, columns(babble, bio, taus)))
            model = insideout.train(set="all", seed=seed, hidden=args.hidden, data=data)
            maes = []
            for m in insideout.MOVEMENTS:
                test = insideout.simulate_movement(m, 0, sensors=args.sensors)
                estimate, _ = model.estimate(np.column_stack(columns(test, bio, taus)))
                error = np.abs(estimate.astype(np.float64) - test["joint_angle_rad"])
                maes.append(float(np.mean(error)) * 180.0 / math.pi)
            per_seed.append(float(np.mean(maes)))
        label = f"{taus[0]:g} ms + {taus[1]:g} ms"
        print(f"{label:16s} " + "  ".join(f"{v:.4f}" for v in per_seed) + f"  mean {np.mean(per_seed):.4f}", flush=True)


if __name__ == "__main__":
    main()
