#!/usr/bin/env python3
"""Straightforward numpy/scipy reference of fly_model's wing dynamics (docs/model.md).

Same equations as model/src/dynamics.rs: exact inverse of eq. (1), the re-derived equation of
motion, eq. (11) normalised by the last stroke extremes (updated at stroke reversals, found as
solve_ivp events), integrated with scipy's adaptive RK45.

  fly_reference.py --params FILE.json [--delta2-um -100] [--sim-s 0.25] [--rtol 1e-6]
      prints the left wing's total stroke over the last 50 ms [deg]
  fly_reference.py --params FILE.json --bench REF_DEG
      loosens rtol until the total stroke stays within 0.1 deg of REF_DEG, times that run and
      prints JSON {cpu_s, wall_s, rtol, total_deg, deviation_deg} (cpu_s: thread CPU time)

FILE.json holds fly_model's flat parameters (FlyParams::to_flat()).
"""
import argparse
import json
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

FREQ_HZ = 80.0
AMP_M = 300e-6
HALF_FLOOR = 1e-3


def make_model(p, delta2_m):
    l1, l2, l3, l4 = p["l1_m"], p["l2_m"], p["l3_m"], p["l4_m"]
    l24 = l2 - l4
    k, b = p["power_stiffness_n_per_m"], p["power_damping_n_s_per_m"]
    jyy, jzz, rcp = p["wing_j_yy_kg_m2"], p["wing_j_zz_kg_m2"], p["wing_r_cp_m"]
    a, bt, c = p["aero_a"], p["aero_b"], p["aero_c_kg_m"]

    def accel(theta, omega, d1cmd, mid, half):
        st, ct = math.sin(theta), math.cos(theta)
        px = l3 * ct + l24 * st
        py = -l3 * st + l24 * ct
        h = l3 + delta2_m - px
        s = math.sqrt(l1 * l1 - h * h)
        d1 = l1 + l24 - py - s
        g = px - h / s * py
        gen = (k * (d1cmd - d1) - b * g * omega) * g
        u = (theta - mid) / half
        if abs(u) >= 1.0:
            psi, sp, cp, sp_dpsi = 0.0, 0.0, 1.0, 0.0
        else:
            w = math.sqrt(1.0 - u * u)
            psi = math.pi / 4 * w
            sp, cp = math.sin(psi), math.cos(psi)
            sinc = math.sin(psi) / psi if psi > 1e-4 else 1.0 - psi * psi / 6.0
            sp_dpsi = -(math.pi / 4) ** 2 * u * sinc / half
        c2a = cp * cp - sp * sp
        drag = -c * omega * abs(omega) * (a * cp * cp + bt * c2a * c2a * sp) * rcp
        inertia = jyy * cp * cp + jzz * sp * sp
        gyro = (jzz - jyy) * cp * sp_dpsi * omega * omega
        return (gen + drag - gyro) / inertia

    return accel


def kinematic(p, d1, d2):
    l1, l2, l3, l4 = p["l1_m"], p["l2_m"], p["l3_m"], p["l4_m"]
    ax, ay = l3 + d2, l1 + l2 - l4 - d1
    d, r = math.hypot(ax, ay), math.hypot(l3, l2 - l4)
    cosine = (d * d + r * r - l1 * l1) / (2 * r * d)
    return -math.pi / 2 + math.acos(cosine) + math.atan2(ax, ay) + math.atan2(l2 - l4, l3)


def simulate(p, delta2_m, sim_s, rtol):
    """Both wings (delta2 = delta3), as fly_model's step() does; returns the left total [deg]."""
    accel = make_model(p, delta2_m)
    lo0, hi0 = kinematic(p, -AMP_M, delta2_m), kinematic(p, AMP_M, delta2_m)
    theta0 = kinematic(p, 0.0, delta2_m)
    ext = [[hi0, lo0], [hi0, lo0]]  # per wing: last max, last min
    y = np.array([theta0, 0.0, theta0, 0.0])
    t = 0.0
    w = 2 * math.pi * FREQ_HZ
    hist_t, hist_th = [], []

    def rhs(tt, yy):
        d1 = AMP_M * math.sin(w * tt)
        out = np.empty(4)
        for i in range(2):
            mx, mn = ext[i]
            mid, half = 0.5 * (mx + mn), max(0.5 * (mx - mn), HALF_FLOOR)
            out[2 * i] = yy[2 * i + 1]
            out[2 * i + 1] = accel(yy[2 * i], yy[2 * i + 1], d1, mid, half)
        return out

    def rev(i):
        f = lambda tt, yy: yy[2 * i + 1]
        f.terminal = True
        return f

    events = [rev(0), rev(1)]
    while t < sim_s:
        sol = solve_ivp(rhs, (t, sim_s), y, method="RK45", rtol=rtol, atol=rtol * 1e-3, events=events, dense_output=False, max_step=2e-4)
        hist_t.extend(sol.t.tolist())
        hist_th.extend(sol.y[0].tolist())
        t = sol.t[-1]
        y = sol.y[:, -1].copy()
        fired = False
        for i in range(2):
            if sol.t_events[i].size:
                th = sol.y_events[i][-1][2 * i]
                acc = rhs(t, y)[2 * i + 1]
                if acc < 0:
                    ext[i][0] = th
                else:
                    ext[i][1] = th
                fired = True
        if fired:
            # Step off the event so that it does not fire again at once.
            t_next = min(sim_s, t + 1e-9)
            y = y + (t_next - t) * rhs(t, y)
            t = t_next
        if sol.status == -1:
            raise RuntimeError(sol.message)
    th = np.array(hist_th)
    tt = np.array(hist_t)
    late = th[tt >= sim_s - 0.05]
    return math.degrees(late.max() - late.min())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--params", required=True)
    ap.add_argument("--delta2-um", type=float, default=-100.0)
    ap.add_argument("--sim-s", type=float, default=0.25)
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--bench", type=float, default=None, help="reference total stroke [deg]")
    a = ap.parse_args()
    with open(a.params) as f:
        p = json.load(f)
    d2 = a.delta2_um * 1e-6
    if a.bench is None:
        print(f"{simulate(p, d2, a.sim_s, a.rtol):.6f}")
        return
    for rtol in [1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 1e-7]:
        total = simulate(p, d2, a.sim_s, rtol)
        if abs(total - a.bench) < 0.1:
            reps = 3
            t0, c0 = time.perf_counter(), time.thread_time()
            for _ in range(reps):
                total = simulate(p, d2, a.sim_s, rtol)
            wall = (time.perf_counter() - t0) / reps
            cpu = (time.thread_time() - c0) / reps
            print(json.dumps({"cpu_s": cpu, "wall_s": wall, "rtol": rtol, "total_deg": total, "deviation_deg": total - a.bench}))
            return
    print(json.dumps({"error": "no rtol reached 0.1 deg"}))
    sys.exit(1)


if __name__ == "__main__":
    main()
