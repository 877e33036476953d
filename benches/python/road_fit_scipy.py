#!/usr/bin/env python3
"""The 8-parameter Boileau & Rakheja fit to a road30 set the scipy way:
`least_squares` (trf, 2-point finite differences) over `lfilter` of each
seat-to-segment transfer function, all trials in one residual vector, from
the published values: the job `coordinator fit --dataset R --model
boileau-rakheja-4dof` does with its multi-start Levenberg-Marquardt
(issue 12's speed comparison; `--criterion` as the CLI's, default pcc).

Preprocessing as biodyn's continuous mode: 2nd-order 15 Hz zero-phase
Butterworth (filtfilt, padlen 3 * (order + 1)), 2 / 15 s cut at each end,
record mean removed; the first second of each trial left out of the
residuals.

    python3 benches/python/road_fit_scipy.py /tmp/road30 [--starts N] [--criterion pcc|rmsd]

Prints the fitted parameters, the cost and the wall time.
"""
import argparse
import csv
import json
import math
import os
import time

import numpy as np
from scipy import signal
from scipy.linalg import expm
from scipy.optimize import least_squares

PUBLISHED = {  # seed 002 Table A.2
    "k1": 90000.0, "c1": 2064.0, "k2": 162800.0, "c2": 4548.0,
    "k3": 183000.0, "c3": 4750.0, "k4": 310000.0, "c4": 400.0,
}
FREE = ["k1", "c1", "k2", "c2", "k3", "c3", "k4", "c4"]
DOFS = ["pelvis", "lower_torso", "upper_torso", "head"]
OUT = ["lower_torso", "upper_torso", "head"]


def load(dirname):
    man = json.load(open(os.path.join(dirname, "manifest.json")))
    fs = man["sample_rate_hz"]
    seg = man["subjects"][0].get("segments_kg", {})
    scale = man["subjects"][0]["mass_kg"] / 55.0
    base = {"pelvis": 12.733, "lower_torso": 8.588, "upper_torso": 28.386, "head": 5.290}
    masses = [seg.get(d, base[d] * scale) for d in DOFS]
    b, a = signal.butter(2, 15.0, fs=fs)
    edge = math.ceil(2 / 15.0 * fs)
    trials = []
    for t in man["trials"]:
        rows = list(csv.reader(open(os.path.join(dirname, t["file"]))))
        head = rows[0]
        data = np.array(rows[1:], dtype=float)
        cols = {}
        for name in ["seat"] + OUT:
            x = signal.filtfilt(b, a, data[:, head.index(name)], padlen=9)
            x = x[edge:len(x) - edge]
            cols[name] = x - x.mean()
        trials.append(cols)
    return fs, masses, trials


def transfer(p, masses, fs):
    """Discrete seat-acceleration -> segment-acceleration filters (FOH)."""
    k = [p["k1"], p["k2"], p["k3"], p["k4"]]
    c = [p["c1"], p["c2"], p["c3"], p["c4"]]
    n = 4
    K = np.zeros((n, n)); C = np.zeros((n, n))
    for i in range(n):
        K[i, i] += k[i]; C[i, i] += c[i]
        if i > 0:
            K[i, i - 1] -= k[i]; K[i - 1, i] -= k[i]; K[i - 1, i - 1] += k[i]
            C[i, i - 1] -= c[i]; C[i - 1, i] -= c[i]; C[i - 1, i - 1] += c[i]
    M = np.diag(masses)
    Mi = np.linalg.inv(M)
    # Relative coordinates to the seat: x'' = -M^-1 (C x' + K x) - 1 * a_seat.
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    B = np.concatenate([np.zeros(n), -np.ones(n)])[:, None]
    # Absolute acceleration = relative + seat = -M^-1 (C x' + K x).
    Cy = np.hstack([-Mi @ K, -Mi @ C])
    D = np.zeros((n, 1))
    sysd = signal.cont2discrete((A, B, Cy, D), 1.0 / fs, method="foh")
    out = []
    for i in (1, 2, 3):
        num, den = signal.ss2tf(sysd[0], sysd[1], sysd[2][i:i + 1], sysd[3][i:i + 1])
        out.append((num[0], den))
    return out


def standardised(x):
    x = x - x.mean()
    n = np.sqrt(x @ x)
    return x / n if n > 0 else x


def residuals(logp, masses, fs, trials, skip, criterion):
    """biodyn's residual vector (src/fit/lm.rs): `rmsd` (s - m) / |m|,
    `pcc` the difference of the standardised series (square sum 2 - 2 PCC),
    each channel weighted 1, the sum a mean over trials."""
    p = dict(zip(FREE, np.exp(logp)))
    filters = transfer(p, masses, fs)
    res = []
    nt = len(trials)
    for tr in trials:
        for (num, den), name in zip(filters, OUT):
            s = signal.lfilter(num, den, tr["seat"])[skip:]
            m = tr[name][skip:]
            if criterion == "rmsd":
                res.append((s - m) / np.sqrt(m @ m) / np.sqrt(3 * nt))
            else:
                res.append((standardised(s) - standardised(m)) / np.sqrt(2 * 3 * nt))
    return np.concatenate(res)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dataset")
    ap.add_argument("--starts", type=int, default=1)
    ap.add_argument("--criterion", choices=["pcc", "rmsd"], default="pcc",
                    help="as coordinator fit's --criterion (default pcc, the CLI's)")
    args = ap.parse_args()
    fs, masses, trials = load(args.dataset)
    skip = int(round(fs))
    x0 = np.log([PUBLISHED[k] for k in FREE])
    lo, hi = x0 - np.log(4.0), x0 + np.log(4.0)
    rng = np.random.default_rng(0)
    started = time.perf_counter()
    best = None
    for s in range(args.starts):
        start = x0 if s == 0 else rng.uniform(lo, hi)
        r = least_squares(residuals, start, bounds=(lo, hi),
                          args=(masses, fs, trials, skip, args.criterion),
                          method="trf", x_scale=1.0)
        if best is None or r.cost < best.cost:
            best = r
    wall = time.perf_counter() - started
    print(json.dumps({
        "parameters": dict(zip(FREE, np.exp(best.x).tolist())),
        "cost": 2 * best.cost,
        "evaluations": int(best.nfev),
        "starts": args.starts,
        "criterion": args.criterion,
        "wall_s": wall,
    }, indent=1))


if __name__ == "__main__":
    main()
