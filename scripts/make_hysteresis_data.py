#!/usr/bin/env python3
"""Synthetic hysteresis data with known Maxwell resistive-capacitor (MRC) elements.

Written from the equations only (dissertation eq. 5.1-5.2 with H(q) of the MRC model, section
2.4.2, Fig. 2.18(c)), independently of the C++ library: plain Python, no numpy.

    Vc' = (V - H(q) - Vc) / (R C) - (T / C) v        q = C Vc + T x
    m v' = T Vc - b v - k x
    H(q) = sum_i clamp(k_i (q - s_i), -v_i, v_i),    s_i <- clamp(s_i, q - v_i/k_i, q + v_i/k_i)

The slips follow the charge as a play operator: the integrator here is classical RK4 with a fixed
step and the slips frozen over each step, then dragged along by the new charge (first order in
the step at a slip change; the step is 0.1 us; halving it moves x by 3e-13 m, 1e-8 of the stroke).
The library instead switches each element between explicit stick and slip modes at CVODE root
functions: two different discretisations of one model.

Usage: make_hysteresis_data.py [OUT] | --check DIR (regenerate and compare with DIR).
Writes into OUT (default data/hysteresis next to this script's repository):
  elements.json      the actuator and the MRC elements (a scenario fragment, SI numbers)
  loading-curve.csv  a slow quasi-static loop 0 -> V_max -> 0 (time_s, v_piezo [V], v_sensor [V]
                     at 8 mV/um, with 0.2 mV rms of seeded sensor noise): the piezo-fit
                     loading-curve input (CH1 voltage, CH2 displacement)
  loading-curve-truth.json  T, the loop width [m, % of stroke] and the remnant of that loop
  release.csv        a driven run from the virgin state: slow loading 0 -> 150 V over 5 ms, hold,
                     a 150 us linear release to 0 V at 8 ms, rest until 20 ms (time_s, v_amp [V]
                     in front of R_damp, x [m]), every 5 us
  release-drive.csv  the drive's breakpoints (time_s, v_amp), linear in between
"""
import json
import math
import os
import random
import sys

# Actuator: PPA40L, Table 3.2, m_total 0.2 kg (3 g load, ch. 3.4.3).
R, C, T, K, B, M = 1.0, 9.6e-6, 27.0, 90e6, 550.0, 0.2
STROKE, V_MAX = 44e-6, 150.0
# Known MRC elements: stiffness [V/C], break-away voltage [V]. Break charges v/k spread over the
# charge range of a 0..150 V loop (q_max ~ 2.5 mC).
ELEMENTS = [(3.0e4, 2.0), (1.2e4, 2.5), (6.0e3, 2.5), (3.0e3, 3.0)]
SENSOR_GAIN = 8e3  # V/m (8 mV/um)
NOISE_RMS = 0.2e-3  # V


def clamp(x, lo, hi):
    return lo if x < lo else hi if x > hi else x


def h_voltage(q, s):
    return sum(clamp(k * (q - si), -v, v) for (k, v), si in zip(ELEMENTS, s))


def follow(q, s):
    return [clamp(si, q - v / k, q + v / k) for (k, v), si in zip(ELEMENTS, s)]


def static_charge(vdrive, s):
    """Quasi-static: I = 0, k x = T Vc, q = (C + T^2/k) Vc; solves V = Vc + H(q) by bisection."""
    ce = C + T * T / K
    vs = sum(v for _, v in ELEMENTS)
    lo, hi = ce * (vdrive - vs) - 1e-9, ce * (vdrive + vs) + 1e-9
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        s_mid = follow(mid, s)
        if mid / ce + h_voltage(mid, s_mid) - vdrive > 0:
            hi = mid
        else:
            lo = mid
    q = 0.5 * (lo + hi)
    return q, follow(q, s)


def loading_curve(out_dir):
    ce = C + T * T / K
    n = 1000  # samples per branch
    t_ramp = 10.0  # s per branch (ch. 3.4.2: 0-150 V over 10 s)
    rng = random.Random(19)
    s = [0.0] * len(ELEMENTS)
    rows, rise, fall = [], [], []
    for i in range(2 * n + 1):
        v = V_MAX * (i / n if i <= n else (2 * n - i) / n)
        q, s = static_charge(v, s)
        x = T / K * (q / ce)
        (rise if i <= n else fall).append((v, x))
        rows.append((t_ramp * i / n, v, SENSOR_GAIN * x + rng.gauss(0.0, NOISE_RMS)))
    with open(os.path.join(out_dir, "loading-curve.csv"), "w") as f:
        f.write("time_s,v_piezo,v_sensor\n")
        for t, v, vs in rows:
            f.write(f"{t:.9g},{v:.9g},{vs:.9g}\n")
    # Loop width: the largest x difference between the branches at equal voltage (same grid).
    width = 0.0
    for (v1, x1) in rise:
        j = n - round(v1 / V_MAX * n)  # fall[j] is at the same voltage
        if 0 <= j < len(fall):
            width = max(width, abs(fall[j][1] - x1))
    width = max(width, abs(fall[-1][1] - rise[0][1]))
    x_top = rise[-1][1]
    truth = {
        "T": T,
        "k": K,
        "C": C,
        "elements": [{"k": k, "v_break": v} for k, v in ELEMENTS],
        "loop_width_m": width,
        "loop_width_pct_of_stroke": 100.0 * width / STROKE,
        "x_at_v_max_m": x_top,
        "remnant_x_m": fall[-1][1],
        "sensor_gain_v_per_m": SENSOR_GAIN,
        "noise_rms_v": NOISE_RMS,
    }
    with open(os.path.join(out_dir, "loading-curve-truth.json"), "w") as f:
        json.dump(truth, f, indent=2)
        f.write("\n")
    return truth


DRIVE = [(0.0, 0.0), (0.5e-3, 0.0), (5.5e-3, V_MAX), (8.0e-3, V_MAX), (8.15e-3, 0.0), (20e-3, 0.0)]


def drive_at(t):
    for (t0, v0), (t1, v1) in zip(DRIVE, DRIVE[1:]):
        if t <= t1:
            return v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    return DRIVE[-1][1]


def release_run(out_dir, h=0.1e-6, dt_out=5e-6):
    def rhs(t, y, s):
        vc, vel, x = y
        q = C * vc + T * x
        i = (drive_at(t) - h_voltage(q, s) - vc) / R
        return (i / C - T / C * vel, (T * vc - B * vel - K * x) / M, vel)

    y = (0.0, 0.0, 0.0)
    s = [0.0] * len(ELEMENTS)
    n = int(round(DRIVE[-1][0] / h))
    every = int(round(dt_out / h))
    rows = [(0.0, 0.0, 0.0)]
    for j in range(n):
        t = j * h
        k1 = rhs(t, y, s)
        k2 = rhs(t + h / 2, tuple(a + h / 2 * b for a, b in zip(y, k1)), s)
        k3 = rhs(t + h / 2, tuple(a + h / 2 * b for a, b in zip(y, k2)), s)
        k4 = rhs(t + h, tuple(a + h * b for a, b in zip(y, k3)), s)
        y = tuple(a + h / 6 * (p + 2 * q + 2 * r + w) for a, p, q, r, w in zip(y, k1, k2, k3, k4))
        s = follow(C * y[0] + T * y[2], s)
        if (j + 1) % every == 0:
            t1 = (j + 1) * h
            rows.append((t1, drive_at(t1), y[2]))
    return rows, s


def check(committed):
    """--check DIR: regenerate into a temporary folder and compare with DIR byte for byte."""
    import filecmp
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        write_all(tmp)
        bad = [f for f in FILES if not filecmp.cmp(os.path.join(tmp, f), os.path.join(committed, f), shallow=False)]
    if bad:
        print(f"make_hysteresis_data: {', '.join(bad)} in {committed} differ from what this script writes", file=sys.stderr)
        return 1
    print(f"make_hysteresis_data: {len(FILES)} files in {committed} are what this script writes")
    return 0


FILES = ["elements.json", "loading-curve.csv", "loading-curve-truth.json", "release.csv", "release-drive.csv"]


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if len(sys.argv) > 2 and sys.argv[1] == "--check":
        sys.exit(check(sys.argv[2]))
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "data", "hysteresis")
    write_all(out_dir)


def write_all(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    truth = loading_curve(out_dir)
    rows, s = release_run(out_dir)
    with open(os.path.join(out_dir, "release.csv"), "w") as f:
        f.write("time_s,v_amp,x\n")
        for t, v, x in rows:
            f.write(f"{t:.9g},{v:.9g},{x:.12g}\n")
    with open(os.path.join(out_dir, "release-drive.csv"), "w") as f:
        f.write("time_s,v_amp\n")
        for t, v in DRIVE:
            f.write(f"{t:.9g},{v:.9g}\n")
    frag = {
        "actuator": {
            "preset": "PPA40L", "R": R, "C": C, "T": T, "m": M, "k": K, "b": B, "stroke": STROKE,
            "hysteresis": {"model": "maxwell", "history": "virgin",
                           "elements": [{"k": k, "v_break": v} for k, v in ELEMENTS]},
        },
        "release_end_x_m": rows[-1][2],
        "release_end_slips_C": s,
    }
    with open(os.path.join(out_dir, "elements.json"), "w") as f:
        json.dump(frag, f, indent=2)
        f.write("\n")
    print(f"loop width {truth['loop_width_m'] * 1e6:.4f} um ({truth['loop_width_pct_of_stroke']:.2f} % of stroke), "
          f"remnant {truth['remnant_x_m'] * 1e6:.4f} um; release ends at x = {rows[-1][2] * 1e6:.4f} um")


if __name__ == "__main__":
    main()
