#!/usr/bin/env python3
"""Generates tests/fixtures/lti_reference.json: independent references for the lti module.

For random stable plants G(sigma) (sigma = s/w0) and random stable discrete controllers C(z):
  - c2d of G by ZOH and Tustin from SciPy (scipy.signal.cont2discrete; time scaled by w0, so the
    discrete result is the same as discretising G(s) at Ts while the input stays well conditioned),
    and the same from GNU Octave's control package (c2d) when Octave is installed;
  - every gain and phase crossing of L = C * G_zoh (discrete) and of G itself (continuous) by
    brute force: a dense frequency grid, sign changes of |L| - 1 and Im L, bracketed by brentq and
    polished with mpmath at 40 digits on the same coefficients. This is the "derived another way"
    reference; the largest closed-loop pole radius comes from mpmath.polyroots at 40 digits;
  - Octave's margin() for the same loops, kept to document where Octave agrees and where it does not.

Needs python3-scipy and python3-mpmath (run with /usr/bin/python3 on Debian) and, optionally,
octave + octave-control.
CI does not run this script; it reads the committed fixture.
    /usr/bin/python3 scripts/gen_lti_fixtures.py
"""
import json, os, shutil, subprocess, tempfile
import mpmath as mp
import numpy as np
from scipy import signal, optimize

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "fixtures", "lti_reference.json")
rng = np.random.default_rng(20261214)


def random_plant():
    """Stable, strictly proper G(sigma) with poles near |sigma| ~ 1 (w0 sets the real scale)."""
    poles = []
    for _ in range(rng.integers(1, 3)):  # 1-2 complex pairs
        wn, z = 10 ** rng.uniform(-0.5, 0.5), 10 ** rng.uniform(-2, -0.3)
        poles += [complex(-z * wn, wn * np.sqrt(1 - z * z)), complex(-z * wn, -wn * np.sqrt(1 - z * z))]
    for _ in range(rng.integers(0, 2)):
        poles.append(-10 ** rng.uniform(-1, 1))
    den = np.real(np.poly(poles))
    nz = rng.integers(0, len(poles) - 1)
    zeros = [(-1 if rng.random() < 0.8 else 1) * 10 ** rng.uniform(-0.5, 1) for _ in range(nz)]
    num = np.real(np.poly(zeros)) if zeros else np.array([1.0])
    num = num * (den[-1] / num[-1])  # DC gain 1
    return num, den


def random_controller(zn, zd):
    """K (z - a)/(z - 1) * (z - b)/(z - c): a PI with a lead/lag, poles on or inside |z| = 1.
    K is chosen for a random gain margin of 1-12 dB at the first -180 deg crossing, then halved
    until the loop is stable, so most loops are stable with finite margins."""
    a, b, c = rng.uniform(0.3, 0.98), rng.uniform(0.0, 0.98), rng.uniform(0.0, 0.98)
    n1, d1 = np.polymul([1, -a], [1, -b]), np.polymul([1, -1], [1, -c])
    gm, _ = crossings(np.polymul(n1, zn), np.polymul(d1, zd), True, np.pi)
    K = 10 ** (-rng.uniform(1, 12) / 20) * (10 ** (gm[0][1] / 20) if gm else 1e-2)
    for _ in range(30):
        if max(abs(np.roots(np.polyadd(np.polymul(d1, zd), K * np.polymul(n1, zn))))) < 1:
            break
        K /= 2
    return K * n1, d1


def freq(num, den, theta, discrete):
    x = np.exp(1j * theta) if discrete else 1j * theta
    return np.polyval(num, x) / np.polyval(den, x)


mp.mp.dps = 40


def mp_freq(num, den, t, discrete):
    x = mp.expj(t) if discrete else mp.mpc(0, t)
    return mp.polyval([mp.mpf(c) for c in num], x) / mp.polyval([mp.mpf(c) for c in den], x)


def polish(num, den, t, discrete, phase):
    """The crossing near t at 40 digits (the coefficients taken as exact)."""
    g = (lambda u: mp_freq(num, den, u, discrete).imag) if phase else (lambda u: abs(mp_freq(num, den, u, discrete)) - 1)
    try:
        return float(mp.findroot(g, (mp.mpf(t) * (1 - 1e-9), mp.mpf(t) * (1 + 1e-9)), solver="secant", tol=1e-35))
    except (ValueError, ZeroDivisionError):
        return t


def max_radius(p):
    r = mp.polyroots([mp.mpf(c) for c in p], maxsteps=500, extraprec=200)
    return float(max(abs(x) for x in r))


def crossings(num, den, discrete, th_max):
    """All |L| = 1 and Im L = 0 (Re L < 0) points on a dense grid, refined with brentq."""
    lo = 1e-7 * (np.pi if discrete else 1.0)  # the lti module ignores crossings below this too
    th = np.unique(np.concatenate([np.geomspace(lo, th_max, 400001), np.linspace(lo, th_max, 400001)]))
    L = freq(num, den, th, discrete)
    gain_f = lambda t: abs(freq(num, den, t, discrete)) - 1.0
    phase_f = lambda t: freq(num, den, t, discrete).imag
    gm, pm = [], []
    for f, out in ((gain_f, pm), (phase_f, gm)):
        v = np.abs(L) - 1.0 if f is gain_f else L.imag
        idx = np.where(np.sign(v[:-1]) * np.sign(v[1:]) < 0)[0]
        for i in idx:
            if f(th[i]) * f(th[i + 1]) >= 0:
                continue
            t = optimize.brentq(f, th[i], th[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
            t = polish(num, den, t, discrete, f is phase_f)
            val = complex(mp_freq(num, den, t, discrete))
            if f is phase_f:
                if val.real >= 0 or abs(val) > 10 ** 7.5 or abs(val) < 10 ** -7.5:  # |GM| <= 150 dB
                    continue
                out.append([t, -20 * np.log10(abs(val))])
            else:
                ang = np.degrees(np.angle(val)) + 180.0
                ang = (ang + 180.0) % 360.0 - 180.0
                out.append([t, ang if ang > -180 else ang + 360])
    if discrete:  # Nyquist: L(-1) is real; a negative value is a -180 deg point
        v = complex(mp_freq(num, den, mp.pi, True))
        if v.real < 0 and 10 ** -7.5 <= abs(v) <= 10 ** 7.5:
            gm.append([np.pi, -20 * np.log10(abs(v))])
    return gm, pm


def octave_run(cases):
    """Octave c2d and margin for every case; None when Octave or its control package is missing."""
    if not shutil.which("octave"):
        return None
    lines = ["pkg load control;", "format long;"]
    for i, c in enumerate(cases):
        g = f"tf({list(c['plant']['num'])}, {list(c['plant']['den'])})"
        h = c["w0"] * c["Ts"]
        lines += [
            f"G = {g};",
            f"Gz = c2d(G, {h!r}, 'zoh'); [n, d] = tfdata(Gz, 'v'); printf('C {i} zoh %s | %s\\n', mat2str(n, 17), mat2str(d, 17));",
            f"Gt = c2d(G, {h!r}, 'tustin'); [n, d] = tfdata(Gt, 'v'); printf('C {i} tustin %s | %s\\n', mat2str(n, 17), mat2str(d, 17));",
            f"L = tf({list(c['loop']['num'])}, {list(c['loop']['den'])}, {c['Ts']!r});",
            f"[gm, pm, wg, wp] = margin(L); printf('M {i} %.17g %.17g %.17g %.17g\\n', 20*log10(gm), pm, wg, wp);",
        ]
    with tempfile.NamedTemporaryFile("w", suffix=".m", delete=False) as f:
        f.write("\n".join(lines) + "\n")
        path = f.name
    try:
        out = subprocess.run(["octave", "--no-gui", "--quiet", path], capture_output=True, text=True, timeout=600).stdout
    finally:
        os.unlink(path)
    res = {}
    parse = lambda s: [float(x) for x in s.strip().strip("[]").replace(";", " ").split()]
    for line in out.splitlines():
        p = line.split(" ", 3)
        if p[0] == "C":
            n, d = p[3].split("|")
            res.setdefault(int(p[1]), {})[p[2]] = {"num": parse(n), "den": parse(d)}
        elif p[0] == "M":
            gm_db, pm, wg, wp = [float(x) for x in line.split()[2:]]
            res.setdefault(int(p[1]), {})["margin"] = {"gm_db": gm_db, "pm_deg": pm, "wg_rad_s": wg, "wp_rad_s": wp}
    return res


def main():
    cases = []
    for i in range(24):
        num, den = random_plant()
        # Sampled 10-300 times faster than the plant's poles (h = w0 Ts in [0.02, 0.6]), as digital
        # control is; half the cases at our 20 us, where Octave's margin() fails.
        Ts = [20e-6, 20e-6, 1e-4, 1e-3][i % 4]
        h = 10 ** rng.uniform(np.log10(0.02), np.log10(0.6))
        w0 = h / Ts
        zn, zd, _ = signal.cont2discrete((num, den), h, method="zoh")
        tn, td, _ = signal.cont2discrete((num, den), h, method="bilinear")
        zn, tn = zn.ravel(), tn.ravel()
        cn, cd = random_controller(zn, zd)
        Ln, Ld = np.polymul(cn, zn), np.polymul(cd, zd)
        gm, pm = crossings(Ln, Ld, True, np.pi)
        cgm, cpm = crossings(num, den, False, 100.0)
        cl = np.polyadd(Ld, Ln)
        cases.append({
            "name": f"random-{i:02d}", "Ts": Ts, "w0": w0,
            "plant": {"num": list(num), "den": list(den)},
            "zoh": {"num": list(zn), "den": list(zd)},
            "tustin": {"num": list(tn), "den": list(td)},
            "controller": {"num": list(cn), "den": list(cd)},
            "loop": {"num": list(Ln), "den": list(Ld)},
            # theta = w Ts (discrete) or w / w0 (continuous); values in dB / deg
            "loop_gain_margins": [[t / Ts / (2 * np.pi), v] for t, v in gm],
            "loop_phase_margins": [[t / Ts / (2 * np.pi), v] for t, v in pm],
            "loop_max_pole_radius": max_radius(cl),
            "plant_gain_margins": [[t * w0 / (2 * np.pi), v] for t, v in cgm],
            "plant_phase_margins": [[t * w0 / (2 * np.pi), v] for t, v in cpm],
        })
    oct = octave_run(cases)
    for i, c in enumerate(cases):
        if oct is None or i not in oct:
            continue
        o = oct[i]
        c["octave"] = o
        m = o.get("margin")
        if m:
            ref_gm = min((v for _, v in c["loop_gain_margins"]), key=abs, default=float("inf"))
            ref_pm = min((v for _, v in c["loop_phase_margins"]), key=abs, default=float("inf"))
            ok = (np.isfinite(m["pm_deg"]) == np.isfinite(ref_pm)) and \
                 (not np.isfinite(ref_pm) or abs(m["pm_deg"] - ref_pm) < 1e-3 * max(1, abs(ref_pm))) and \
                 (not np.isfinite(ref_gm) or abs(m["gm_db"] - ref_gm) < 1e-3 * max(1, abs(ref_gm)))
            c["octave_margin_agrees"] = bool(ok)
    def finite(o):  # JSON has no NaN / Infinity: write them as null
        if isinstance(o, float) and not np.isfinite(o):
            return None
        if isinstance(o, dict):
            return {k: finite(v) for k, v in o.items()}
        if isinstance(o, list):
            return [finite(v) for v in o]
        return o

    cases = finite(cases)
    with open(OUT, "w") as f:
        json.dump({"generator": "scripts/gen_lti_fixtures.py", "cases": cases}, f, indent=1)
        f.write("\n")
    n_oct = sum(1 for c in cases if "octave_margin_agrees" in c)
    bad = [c["name"] for c in cases if c.get("octave_margin_agrees") is False]
    print(f"wrote {OUT}: {len(cases)} cases, Octave margin checked on {n_oct}, disagrees on {len(bad)}: {bad}")


if __name__ == "__main__":
    main()
