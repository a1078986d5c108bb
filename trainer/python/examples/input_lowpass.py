#!/usr/bin/env python3
"""What a causal low-pass on the network's inputs buys the bio-inspired set under real sensors.

    python3 trainer/python/examples/input_lowpass.py [--sensors typical] [--seeds 0,1,2] [--taus-ms 0,1,2,5,10,20]
        [--filter all|tensions|motors]

For each time constant tau it measures 15 s of babbling with the sensor preset, filters every input column with the
same causal first-order low-pass (y[n] = y[n-1] + a*(x[n] - y[n-1]), a = 1 - exp(-dt/tau); tau = 0 leaves the
signals as measured), trains the bio-inspired 6-15-1 network on it (trainlm, the package's defaults), and scores it
on the four test movements measured by the same preset and filtered the same way. It prints the MAE per movement
(mean over the seeds) and the overall mean. The filter is what a firmware would run on each input before the network,
so the MCU computes the inputs exactly as training did.
"""

import argparse
import math

import numpy as np

import insideout

DT_S = 1e-3


def lowpass(columns, names, tau_ms):
    if tau_ms <= 0:
        return dict(columns)
    a = 1.0 - math.exp(-DT_S / (tau_ms * 1e-3))
    out = dict(columns)
    for name in names:
        x = np.asarray(columns[name], dtype=np.float64)
        y = np.empty_like(x)
        acc = x[0]
        for n, v in enumerate(x):
            acc += a * (v - acc)
            y[n] = acc
        out[name] = y
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sensors", default="typical")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--taus-ms", default="0,1,2,5,10,20")
    parser.add_argument("--filter", choices=["all", "tensions", "motors"], default="all",
                        help="which inputs the low-pass filters (the others stay as measured)")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    taus = [float(t) for t in args.taus_ms.split(",")]
    movements = insideout.MOVEMENTS
    print(f"sensors {args.sensors}, seeds {seeds}, low-pass on {args.filter}; MAE in degrees, mean over seeds")
    print("tau_ms  " + "  ".join(m for m in movements) + "  mean")
    for tau in taus:
        per_movement = {m: [] for m in movements}
        for seed in seeds:
            babble = insideout.simulate_babble(15.0, seed, sensors=args.sensors)
            probe = insideout.train(seconds=1.0, seed=seed, epochs=1)
            names = probe.inputs
            filtered_names = [n for n in names if args.filter == "all" or (args.filter == "tensions") == ("tension" in n)]
            data = lowpass(babble, filtered_names, tau)
            model = insideout.train(set="bio", seed=seed, data={k: data[k] for k in ["time_s", "joint_angle_rad", *names]})
            for m in movements:
                test = insideout.simulate_movement(m, 0, sensors=args.sensors)
                filtered = lowpass(test, filtered_names, tau)
                estimate, _ = model.estimate({k: filtered[k] for k in names})
                truth = np.asarray(test["joint_angle_rad"])
                per_movement[m].append(float(np.mean(np.abs(estimate.astype(np.float64) - truth))) * 180.0 / math.pi)
        means = [float(np.mean(per_movement[m])) for m in movements]
        print(f"{tau:6g}  " + "  ".join(f"{v:.4f}" for v in means) + f"  {np.mean(means):.4f}", flush=True)


if __name__ == "__main__":
    main()
