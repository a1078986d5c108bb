#!/usr/bin/env python3
"""The LM epoch of `benches/lm_epoch.rs` written in numpy/scipy (OpenBLAS), timed beside the Rust engine in the
same run, with the ratio.

    python3 trainer/benches/peer_numpy.py [--epochs 300] [--rust-threads N]

Needs numpy and scipy (`pip install numpy scipy threadpoolctl`). It builds and runs
`cargo run --release -p trainer --example lm_epoch_time` for the Rust figure. Both sides do the same work per epoch,
on the same shapes (10 501 training samples of 15 001, 6 inputs, H = 15, P = 121 parameters):

- the Jacobian J (N x P) of the network output from the cached hidden activations, e = s (t - y), the SSE;
- the upper triangle of JᵀJ (BLAS dsyrk) and Jᵀe;
- the validation and test forward passes;
- JᵀJ + μI, its Cholesky factorisation and solve (LAPACK potrf/potrs);
- the trial step's forward pass over the training set (whose hidden activations the next epoch reuses).

Where OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE are set (this workplace sets them on some CPUs), OpenBLAS runs an older
kernel; for numpy's best, run with both unset: `env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE python3 ...`. The
script prints the BLAS it uses (threadpoolctl) so the figure says which kernel ran.
"""

import argparse
import importlib.util
import os
import re
import subprocess
import sys
import time

SAMPLES, INPUTS, HIDDEN = 15_001, 6, 15
TRAIN = 10_501


def numpy_epoch_ms(epochs):
    import numpy as np
    from scipy.linalg import blas, cho_factor, cho_solve

    rng = np.random.default_rng(1)
    x = rng.uniform(-1.0, 1.0, size=(SAMPLES, INPUTS))
    t = 1.0 + 0.5 * np.sin(x[:, 0] + 0.3 * x[:, 1] * x[:, 2]) + 0.1 * x[:, 3] * x[:, 4] - 0.05 * x[:, 5]
    lo, hi = x.min(axis=0), x.max(axis=0)
    xn = 2.0 * (x - lo) / (hi - lo) - 1.0
    tn = 2.0 * (t - t.min()) / (t.max() - t.min()) - 1.0
    scale = 0.5 * (t.max() - t.min())
    order = rng.permutation(SAMPLES)
    train, val, test = order[:TRAIN], order[TRAIN:TRAIN + 2250], order[TRAIN + 2250:]
    xt, tt = np.ascontiguousarray(xn[train]), tn[train]
    xv, tv, xs, ts = xn[val], tn[val], xn[test], tn[test]
    p = HIDDEN * INPUTS + 2 * HIDDEN + 1
    params = rng.uniform(-1.0, 1.0, size=p)

    def unpack(w):
        w1 = w[: HIDDEN * INPUTS].reshape(HIDDEN, INPUTS)
        b1 = w[HIDDEN * INPUTS: HIDDEN * INPUTS + HIDDEN]
        w2 = w[HIDDEN * INPUTS + HIDDEN: HIDDEN * INPUTS + 2 * HIDDEN]
        return w1, b1, w2, w[-1]

    def forward(w, xx):
        w1, b1, w2, b2 = unpack(w)
        h = np.tanh(xx @ w1.T + b1)
        return h, h @ w2 + b2

    def sse(w, xx, tgt):
        _, y = forward(w, xx)
        e = scale * (tgt - y)
        return float(e @ e)

    hidden, _ = forward(params, xt)
    jac = np.empty((TRAIN, p))

    def one_epoch(w, h):
        _, _, w2, b2 = unpack(w)
        y = h @ w2 + b2
        e = scale * (tt - y)
        v = scale * w2 * (1.0 - h * h)
        jac[:, : HIDDEN * INPUTS] = (v[:, :, None] * xt[:, None, :]).reshape(TRAIN, HIDDEN * INPUTS)
        jac[:, HIDDEN * INPUTS: HIDDEN * INPUTS + HIDDEN] = v
        jac[:, HIDDEN * INPUTS + HIDDEN: -1] = scale * h
        jac[:, -1] = scale
        jtj = blas.dsyrk(1.0, jac, trans=1)  # upper triangle of JᵀJ
        jte = jac.T @ e
        vt = (sse(w, xv, tv), sse(w, xs, ts))
        m = jtj + np.triu(jtj, 1).T + 1e-3 * np.eye(p)
        delta = cho_solve(cho_factor(m), jte)
        trial = w + 1e-9 * delta
        h_trial, y_trial = forward(trial, xt)
        e_trial = scale * (tt - y_trial)
        return float(e @ e), vt, float(e_trial @ e_trial), h_trial

    for _ in range(30):
        one_epoch(params, hidden)
    times = []
    for _ in range(epochs):
        started = time.perf_counter()
        one_epoch(params, hidden)
        times.append((time.perf_counter() - started) * 1e3)
    times.sort()
    return times[len(times) // 2], times[0]


def blas_info():
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "threadpoolctl not installed: BLAS kernel unknown"
    parts = []
    for pool in threadpool_info():
        if pool.get("user_api") == "blas":
            parts.append(f"{pool.get('internal_api')} {pool.get('version')} {pool.get('architecture')}, "
                         f"{pool.get('num_threads')} threads")
    return "; ".join(parts) or "no BLAS pool found"


def rust_epoch_ms(epochs, threads):
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = dict(os.environ)
    if threads is not None:
        env["LM_THREADS"] = str(threads)
    out = subprocess.run(
        ["cargo", "run", "--release", "--quiet", "-p", "trainer", "--example", "lm_epoch_time", "--", str(epochs)],
        cwd=root, env=env, check=True, capture_output=True, text=True,
    ).stdout
    line = next(l for l in out.splitlines() if l.startswith("rust_epoch_ms"))
    fields = dict(re.findall(r"(\w+)=([\w.]+)", line))
    return float(fields["median"]), float(fields["min"]), line


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--epochs", type=int, default=300, help="timed epochs per side (after 30 warm-up epochs)")
    parser.add_argument("--rust-threads", type=int, default=None, help="LM_THREADS for the Rust side")
    args = parser.parse_args()
    # Found, not imported: OpenBLAS's threads are not to run beside the Rust measurement.
    if importlib.util.find_spec("numpy") is None or importlib.util.find_spec("scipy") is None:
        sys.exit("peer_numpy.py needs numpy and scipy: pip install numpy scipy threadpoolctl")
    rust_median, rust_min, rust_line = rust_epoch_ms(args.epochs, args.rust_threads)
    np_median, np_min = numpy_epoch_ms(args.epochs)
    coretype = os.environ.get("OPENBLAS_CORETYPE")
    print(f"shapes: {TRAIN} training samples of {SAMPLES}, {INPUTS} inputs, H = {HIDDEN}, "
          f"P = {HIDDEN * INPUTS + 2 * HIDDEN + 1}")
    print(f"rust:  epoch median {rust_median:.3f} ms, min {rust_min:.3f} ms  ({rust_line})")
    print(f"numpy: epoch median {np_median:.3f} ms, min {np_min:.3f} ms  ({blas_info()}; "
          f"OPENBLAS_CORETYPE={coretype or 'unset'})")
    print(f"ratio numpy / rust: {np_median / rust_median:.2f}x (medians), {np_min / rust_min:.2f}x (minima)")


if __name__ == "__main__":
    main()
