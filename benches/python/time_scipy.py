#!/usr/bin/env python3
"""The same jobs done the Python way of seed 000, timed on this machine.

Run: python3 benches/python/time_scipy.py
Prints ns per sample for one 4000-sample simulation of the bump study's
2-DOF model (scipy.signal.lsim, and cont2discrete(FOH) + lfilter), and the
cost of a grid of such simulations scored by PCC (what seed 000's MATLAB
script did, one simulation at a time). Not part of the test suite.
"""
import time
import numpy as np
from scipy import signal

fs, n = 1000.0, 4000
t = np.arange(n) / fs
u = np.sin(np.arange(n) * 0.02) * np.exp(-((np.arange(n) - 800.0) / 300.0) ** 2)
m_t, m_h = 0.597 * 80.0, 0.081 * 80.0


def ss(k1, c1, k2, c2):
    M = np.diag([m_t, m_h])
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    C = np.array([[c1 + c2, -c2], [-c2, c2]])
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ C]])
    B = np.array([[0], [0], [-1], [-1]])
    Cy = np.hstack([-Mi @ K, -Mi @ C])
    return A, B, Cy, np.zeros((2, 1))


def best_of(f, reps):
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter(); f(); best = min(best, time.perf_counter() - t0)
    return best


A, B, Cy, D = ss(48000, 1482, 23000, 238)
sys = signal.StateSpace(A, B, Cy, D)
lsim = best_of(lambda: signal.lsim(sys, u, t), 20)


def foh_lfilter(k1, c1, k2, c2):
    A, B, Cy, D = ss(k1, c1, k2, c2)
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, Cy, D), 1 / fs, method="foh")
    out = []
    for row in range(2):
        b, a = signal.ss2tf(Ad, Bd, Cd[row:row + 1], Dd[row:row + 1])
        out.append(signal.lfilter(b[0], a, u))
    return out


fast = best_of(lambda: foh_lfilter(48000, 1482, 23000, 238), 50)
target = foh_lfilter(48000, 1482, 23000, 238)

# A 4-parameter grid of 7 points per axis (2401 points), scored by PCC.
axes = [np.geomspace(v / 4, v * 4, 7) for v in (48000, 1482, 23000, 238)]
t0 = time.perf_counter()
count = 0
for k1 in axes[0]:
    for c1 in axes[1]:
        for k2 in axes[2]:
            for c2 in axes[3]:
                y = foh_lfilter(k1, c1, k2, c2)
                _ = [np.corrcoef(y[i], target[i])[0, 1] for i in range(2)]
                count += 1
grid = time.perf_counter() - t0
print(f"lsim, 2-DOF, {n} samples: {lsim * 1e6:.0f} us = {lsim / n * 1e9:.0f} ns/sample")
print(f"cont2discrete(foh) + lfilter, 2-DOF, {n} samples: {fast * 1e6:.0f} us = {fast / n * 1e9:.0f} ns/sample")
print(f"grid of {count} points (cont2discrete + lfilter + corrcoef): {grid:.2f} s = {grid / count * 1e6:.0f} us/point = {grid / count / n * 1e9:.1f} ns/sample/point")
