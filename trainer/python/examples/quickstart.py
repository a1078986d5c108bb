"""insideout from Python: babble, train, estimate, score, save. Run after `pip install ./trainer/python`:

    python trainer/python/examples/quickstart.py
"""

import time

import numpy as np

import insideout

# 1. Motor babbling on the simulated plant (15 s, seed 0): a dict of float64 columns, units in the names.
babble = insideout.simulate_babble(15.0, seed=0)
print(f"babbling: {len(babble['time_s'])} samples; columns {', '.join(list(babble)[:6])}, ...")

# 2. Train the bio-inspired 6-15-1 network with the faster LM mode (`mode="trainlm"`, the default, is the paper's).
started = time.perf_counter()
last = {}
model = insideout.train(set="bio", seconds=15.0, seed=0, mode="fast", epochs=2000, progress=last.update)
print(f"trained {model} in {time.perf_counter() - started:.1f} s; last epoch {last['epoch']}")

# 3. Estimate on a test movement, as the firmware would (f32, bit for bit), from the dict or a 2-D array.
movement = insideout.simulate_movement("angle_sin_stiff_sin", seed=0)
angles_rad, extrapolating = model.estimate(movement)
error_deg = np.degrees(np.abs(movement["joint_angle_rad"] - angles_rad))
print(f"angle_sin_stiff_sin: MAE {error_deg.mean():.2e} deg, {extrapolating.mean():.1%} of samples extrapolating")

# 4. The command line's metrics on all four test movements.
for name, metrics in insideout.evaluate(model).items():
    print(f"  {name:22} MAE {metrics['mae_deg']:.2e} deg  max {metrics['max_abs_deg']:.2e} deg")

# 5. The weight blob for the firmware (`insideout inspect model.postcard` reads it too).
model.save("model.postcard")
assert insideout.Model.load("model.postcard") == model
print("wrote model.postcard:", model.info["bytes"], "bytes, CRC", model.info["crc32"])
