"""Control the joint on the estimate: a bio-inspired and a motor-only network drive the four test movements in
closed loop (docs/closed-loop.md), beside true-state feedback. Run after `pip install ./trainer/python`:

    python trainer/python/examples/closed_loop.py
"""

import insideout

networks = {
    set_name: insideout.train(set=set_name, seconds=15.0, seed=0, mode="fast", epochs=2000)
    for set_name in ("bio", "motor-pos-vel")
}

print(f"{'set':14} {'feedback':38} {'movement':22} {'RMS (deg)':>10} {'true state':>10} {'ratio':>7}")
for set_name, model in networks.items():
    # The bio network's robot has load cells: "auto" reads them (tensions and their rates) in the controller.
    # "model" is the paper's controller fed the estimate alone, the only choice for a motor-only network.
    for tensions in ("auto", "model") if set_name == "bio" else ("auto",):
        for movement in insideout.MOVEMENTS:
            run = insideout.closed_loop(model, movement, seconds=20.0, tensions=tensions)
            rms, truth = run["estimate"]["tracking_rms_deg"], run["true_state"]["tracking_rms_deg"]
            end = run["estimate"]["ended_early"]
            if end is not None:
                shown = f"lost at {end['time_s']:.2f} s: {end['reason']}"
            else:
                shown = f"{rms:10.3f} {truth:10.3f} {rms / truth:7.2f}"
            feedback = run["feedback"].rsplit(", ", 1)[0]  # without the delay
            print(f"{set_name:14} {feedback:38} {movement:22} {shown}")
