#!/usr/bin/env python3
"""Speed and agreement benchmark: handpos against what a user would write without it.

Runs the paper's case study (Paliotta, Lefeber, Pettersen, CDC 2016, Sec. VII: LAUV at its pivot
point, l = 1 m, kv = 10, kp = 0.5, kI = 0.007, line along x at 1 m/s, current (-0.05, 0.16) m/s,
h(0) = (-10, 50) m, psi(0) = 45 deg, at rest) in one process, four ways:

  (1) handpos ``Simulator.run()``: hold sampling, dt = 0.01 s, loop in Rust, recording every step;
  (2) handpos ``Simulator.step()`` called from a Python ``for`` loop;
  (3) plain NumPy: the same equations and the same hold/RK4 scheme, written as a competent user
      would write them (numpy arrays, np.cos, a Python loop over steps, an RK4 function);
  (4) scipy ``solve_ivp`` (DOP853, rtol = atol = 1e-12) on the continuous closed loop
      (controller evaluated inside every stage, the closed loop of Theorem 1).

It prints per-step cost, steps per second and each method's ratio to (1), and checks that the
four agree (so nobody races a wrong answer):
  * (4) against the independent reference ``case-study-reference.csv`` at all its rows;
  * (3) against (1) after the same number of steps (same algorithm: ~1e-9);
  * (2) against (1) after the full run (same code path: ~1e-12);
  * the hold runs against (4) at the same time (zero-order hold versus continuous: O(dt));
  * the end state against the steady state of Theorem 1 (crab angle, u_r -> U_d, v_r, r -> 0).

Results are appended, dated and with the machine, to ``benches/RESULTS.md`` (``--no-record`` to
skip). The NumPy loop is slow (tens of microseconds per step), so ``--numpy-steps`` times only a
prefix of the run; the output says so.

    python benches/compare.py                 # everything, appends to benches/RESULTS.md
    python benches/compare.py --no-handpos    # only (3) and (4), e.g. before the module is built
"""

from __future__ import annotations

import argparse
import datetime as _dt
import gc
import math
import platform
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import scipy
from scipy.integrate import solve_ivp

from machine import machine_info

BENCH_DIR = Path(__file__).resolve().parent
REPO_DIR = BENCH_DIR.parent
DEFAULT_RESULTS = BENCH_DIR / "RESULTS.md"
DEFAULT_REFERENCE = REPO_DIR / "crates" / "handpos-core" / "tests" / "data" / "case-study-reference.csv"
DEFAULT_VESSEL = REPO_DIR / "data" / "vessels" / "lauv.toml"

# ------------------------------------------------------------------------------------------------
# The case study
# ------------------------------------------------------------------------------------------------

DT_S = 0.01
DURATION_S = 600.0
HAND_DISTANCE_M = 1.0
KP = (0.5, 0.5)
KV = (10.0, 10.0)
KI = (0.007, 0.007)
U_D = 1.0                       # line along the NED x axis from the origin: xi1d = u_d t, xi2d = 0
CURRENT = (-0.05, 0.16)         # m/s, NED, unknown to the controller
HAND_0 = (-10.0, 50.0)          # m
PSI_0 = math.radians(45.0)


def load_vessel(path):
    """data/vessels/lauv.toml: M, D, B about the centre, and [reference_values] at the pivot."""
    with open(path, "rb") as fh:
        v = tomllib.load(fh)
    if v.get("frame") != "centre":
        raise SystemExit(f"{path}: expected frame = \"centre\", got {v.get('frame')!r}")
    return v["mass"], v["damping"], v["actuation"], v.get("reference_values", {})


def pivot_model(mass, damping, actuation):
    """Move a model given about the centre to its pivot point (Assumption 5, docs/ERRATA.md 'The pivot point').

    Returns the pivot offset x_P and M_P = T'MT, D_P = T'DT, B_P = T'B with
    T = [[1,0,0],[0,1,-x_P],[0,0,1]] (velocities at the centre = T * velocities at the pivot)."""
    m, d, b = (np.asarray(a, dtype=float) for a in (mass, damping, actuation))
    g = np.linalg.solve(m, b)                  # G = M^-1 B
    x_p = -g[1, 1] / g[2, 1]                   # zero sway row of M_P^-1 B_P
    t = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -x_p], [0.0, 0.0, 1.0]])
    return x_p, t.T @ m @ t, t.T @ d @ t, t.T @ b


def paper_coefficients(m, d):
    """Appendix I, eq. (39)-(43) with the denominators of docs/ERRATA.md item 1, det = m22 m33 - m23^2."""
    m11, m22, m23, m33 = m[0, 0], m[1, 1], m[1, 2], m[2, 2]
    d11, d22, d23, d32, d33 = d[0, 0], d[1, 1], d[1, 2], d[2, 1], d[2, 2]
    det = m22 * m33 - m23 ** 2
    return {
        "m11": m11, "m22": m22, "m23": m23, "m33": m33,
        "d11": d11, "d22": d22, "d23": d23, "d32": d32, "d33": d33, "det": det,
        "X1": (m11 * m33 - m23 ** 2) / det, "X2": (d33 * m23 - d23 * m33) / det,
        "Y1": (m11 - m22) * m23 / det, "Y2": (d22 * m33 - d32 * m23) / det,
        # F_r(u, v, r) = (Frv0 + Frvu u) v + (Frr0 + Frru u) r, eq. (43)
        "Frv0": (m23 * d22 - m22 * d32) / det, "Frvu": -m22 * (m22 - m11) / det,
        "Frr0": (m23 * d23 - m22 * d33) / det, "Frru": (m23 * m11 - m22 * m23) / det,
    }


def initial_state():
    """Pivot-point state [x, y, psi, u_r, v_r, r] with the hand position at HAND_0, at rest."""
    c, s = math.cos(PSI_0), math.sin(PSI_0)
    return np.array([HAND_0[0] - HAND_DISTANCE_M * c, HAND_0[1] - HAND_DISTANCE_M * s,
                     PSI_0, 0.0, 0.0, 0.0])


# ------------------------------------------------------------------------------------------------
# (3) and (4): plain NumPy, as a user without the package would write it
# ------------------------------------------------------------------------------------------------

def build_numpy_closed_loop(m_p, d_p, b_p):
    """Closed loop in plain NumPy. Returns (control, plant_rhs, rk4_step, run_hold, rhs_continuous).

    Written the way a competent user writes it from the paper: model matrices and RK4, nothing
    clever, nothing deliberately slow."""
    minv = np.linalg.inv(m_p)
    m11, m22, m23 = m_p[0, 0], m_p[1, 1], m_p[1, 2]
    k = paper_coefficients(m_p, d_p)
    d11, X1, X2, Y1, Y2 = k["d11"], k["X1"], k["X2"], k["Y1"], k["Y2"]
    Frv0, Frvu, Frr0, Frru = k["Frv0"], k["Frvu"], k["Frr0"], k["Frru"]
    g = minv @ b_p                              # [[b11/m11, 0], [0, 0], [0, g32]]
    f_per_tau = np.array([1.0 / g[0, 0], 1.0 / g[2, 1]])
    l = HAND_DISTANCE_M
    kp, kv, ki = np.array(KP), np.array(KV), np.array(KI)
    V = np.array([CURRENT[0], CURRENT[1], 0.0])
    vel_d = np.array([U_D, 0.0])                # xi3d = u_d, xi4d = 0

    def hand_error(t, state):
        """Hand-position error h - h_d (line frame = NED here)."""
        x, y, psi = state[0], state[1], state[2]
        return np.array([x + l * np.cos(psi) - U_D * t, y + l * np.sin(psi)])

    def control(t, state, e, integral):
        """Eq. (6), (8) (with l r^2), (9), (12): returns the physical inputs f = [thrust, rudder]."""
        psi, u, v, r = state[2], state[3], state[4], state[5]
        c, s = np.cos(psi), np.sin(psi)
        xi_v = np.array([u * c - v * s - r * l * s, u * s + v * c + r * l * c])   # (6e), (6f)
        F_u = (m22 * v + m23 * r) * r / m11 - d11 / m11 * u                       # (39)
        F_r = (Frv0 + Frvu * u) * v + (Frr0 + Frru * u) * r                       # (43)
        X = -X1 * u + X2
        Y = -Y1 * u - Y2
        rot = np.array([[c, -s], [s, c]])
        F_xi = rot @ np.array([F_u - v * r - l * r * r,                           # (8)
                               u * r + X * r + Y * v + F_r * l])
        mu = -kv * (xi_v - vel_d) - kp * e - ki * integral                        # (12)
        B_psi = np.array([[c, -l * s], [s, l * c]])
        tau = np.linalg.solve(B_psi, mu - F_xi)                                   # (9)
        return tau * f_per_tau                                 # tau_u = (b11/m11) T, tau_r = g32 d

    def plant_rhs(state, f):
        """Eq. (1): eta' = R(psi) nu_r + V, M nu_r' + C(nu_r) nu_r + D nu_r = B f."""
        psi = state[2]
        nu = state[3:6]
        u, v, r = nu
        c, s = np.cos(psi), np.sin(psi)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        C = np.array([[0.0, 0.0, -(m22 * v + m23 * r)],
                      [0.0, 0.0, m11 * u],
                      [m22 * v + m23 * r, -m11 * u, 0.0]])
        nu_dot = minv @ (b_p @ f - C @ nu - d_p @ nu)
        return np.concatenate((R @ nu + V, nu_dot))

    def rk4_step(state, f, dt):
        k1 = plant_rhs(state, f)
        k2 = plant_rhs(state + 0.5 * dt * k1, f)
        k3 = plant_rhs(state + 0.5 * dt * k2, f)
        k4 = plant_rhs(state + dt * k3, f)
        return state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def run_hold(state0, dt, n_steps):
        """Hold sampling: controller once per step at (t_k, x_k), inputs held over the RK4 step;
        integral by the trapezoid rule, I_0 = 0. Returns the recorded states (n_steps+1, 6)."""
        states = np.empty((n_steps + 1, 6))
        state = np.array(state0, dtype=float)
        states[0] = state
        integral = np.zeros(2)
        e_prev = None
        for k in range(n_steps):
            t = k * dt
            e = hand_error(t, state)
            if e_prev is not None:
                integral = integral + 0.5 * dt * (e_prev + e)
            f = control(t, state, e, integral)
            state = rk4_step(state, f, dt)
            states[k + 1] = state
            e_prev = e
        return states

    def rhs_continuous(t, z):
        """8 states: plant and the integral of the hand-position error; controller in every stage."""
        state, integral = z[:6], z[6:]
        e = hand_error(t, state)
        f = control(t, state, e, integral)
        return np.concatenate((plant_rhs(state, f), e))

    return {"hand_error": hand_error, "control": control, "plant_rhs": plant_rhs,
            "rk4_step": rk4_step, "run_hold": run_hold, "rhs_continuous": rhs_continuous,
            "f_per_tau": f_per_tau, "g": g, "coefficients": k}


# ------------------------------------------------------------------------------------------------
# Timing helpers
# ------------------------------------------------------------------------------------------------

def timed(fn, repeats, setup=None):
    """Best wall time (time.perf_counter) of `repeats` calls of fn(), with the GC off as timeit
    does; with `setup`, each call is fn(setup()) and setup is not timed.
    Returns (best_s, all_times_s, last_result)."""
    times, result = [], None
    gc_was_on = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            args = () if setup is None else (setup(),)
            t0 = time.perf_counter()
            result = fn(*args)
            times.append(time.perf_counter() - t0)
    finally:
        if gc_was_on:
            gc.enable()
    return min(times), times, result


def fmt_rate(x):
    return f"{x:,.0f}"


def load_reference(path):
    with open(path, encoding="utf-8") as fh:
        lines = [ln for ln in fh if not ln.startswith("#") and ln.strip()]
    names = lines[0].strip().split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return names, data


def import_handpos():
    """Returns the handpos module, or None with a reason."""
    try:
        import handpos  # noqa: PLC0415
    except ImportError as exc:
        return None, f"cannot import handpos ({exc})"
    if not hasattr(handpos, "Simulator"):
        try:
            from handpos import _handpos as native  # noqa: PLC0415
        except ImportError as exc:
            return None, f"handpos has no Simulator and its native module is missing ({exc})"
        handpos = native
    return handpos, None


def handpos_version(hp):
    for mod in (hp, getattr(hp, "_handpos", None)):
        v = getattr(mod, "__version__", None) if mod is not None else None
        if v:
            return str(v)
    return "unknown"


# ------------------------------------------------------------------------------------------------
# Main
# ------------------------------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--numpy-steps", type=int, default=6000,
                    help="steps of the NumPy loop (3) to time, from t = 0 (default 6000 = 60 s; "
                         "60000 = the whole run)")
    ap.add_argument("--repeats", type=int, default=7,
                    help="repeats of the fast handpos measurements (best is reported; default 7)")
    ap.add_argument("--numpy-repeats", type=int, default=1,
                    help="repeats of the NumPy loop and of solve_ivp (default 1)")
    ap.add_argument("--no-handpos", action="store_true",
                    help="run only (3) and (4), e.g. before the native module is built")
    ap.add_argument("--no-record", action="store_true",
                    help=f"do not append to {DEFAULT_RESULTS.relative_to(BENCH_DIR.parent)}")
    ap.add_argument("--results", type=Path, default=DEFAULT_RESULTS, help="results file")
    ap.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE,
                    help="case-study reference CSV (independent DOP853 run, every 10 s)")
    ap.add_argument("--vessel", type=Path, default=DEFAULT_VESSEL,
                    help="vessel TOML, frame = centre (default data/vessels/lauv.toml; it must be "
                         "the model behind handpos.Vessel.lauv())")
    args = ap.parse_args(argv)

    n_total = int(round(DURATION_S / DT_S))
    if not 1 <= args.numpy_steps <= n_total:
        ap.error(f"--numpy-steps must be in 1..{n_total}")
    if args.repeats < 1 or args.numpy_repeats < 1:
        ap.error("repeats must be >= 1")
    n_np = args.numpy_steps

    hp = None
    if not args.no_handpos:
        hp, why = import_handpos()
        if hp is None:
            print(f"compare.py: handpos is not available: {why}.\n"
                  "Build it first (maturin develop --release, in the venv), or pass --no-handpos "
                  "to run only the NumPy and solve_ivp parts.", file=sys.stderr)
            return 2

    checks = []             # (name, value, tolerance, passed)

    def check(name, value, tol):
        ok = bool(np.isfinite(value) and value <= tol)
        checks.append((name, float(value), tol, ok))
        return ok

    # --- model at the pivot point, and a check of the derivation --------------------------------
    mass_c, damping_c, actuation_c, pivot_ref = load_vessel(args.vessel)
    x_p, m_p, d_p, b_p = pivot_model(mass_c, damping_c, actuation_c)
    loop = build_numpy_closed_loop(m_p, d_p, b_p)
    coef = loop["coefficients"]
    print("Model: LAUV moved to its pivot point")
    print(f"  x_P = {x_p:.6f} m   m23 = {m_p[1, 2]:.4f}   X1 = {coef['X1']:.4f}   "
          f"X2 = {coef['X2']:.4f}   Y1 = {coef['Y1']:.4f}   Y2 = {coef['Y2']:.4f}")
    print(f"  M_P^-1 B_P = {np.array2string(loop['g'], precision=6, suppress_small=False)}"
          .replace("\n", ""))
    mine_ref = {"pivot_offset_m": x_p, "m23_pivot": m_p[1, 2], "X1": coef["X1"],
                "X2": coef["X2"], "Y1": coef["Y1"], "Y2": coef["Y2"]}
    ref_dev = max((abs(mine_ref[kname] - float(val)) for kname, val in pivot_ref.items()
                   if kname in mine_ref), default=float("nan"))
    check(f"pivot model vs {args.vessel.name} [reference_values] (4 dp)", ref_dev, 6e-5)
    check("sway row of M_P^-1 B_P", float(np.max(np.abs(loop["g"][1]))), 1e-12)
    # Component form (3d)-(3f) with Appendix I (docs/ERRATA.md) against the matrix form of (1b).
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(20):
        st = rng.normal(size=6)
        u, v, r = st[3:]
        fz = np.zeros(2)
        nd = loop["plant_rhs"](st, fz)[3:]
        comp = np.array([(coef["m22"] * v + coef["m23"] * r) * r / coef["m11"]
                         - coef["d11"] / coef["m11"] * u,
                         (-coef["X1"] * u + coef["X2"]) * r + (-coef["Y1"] * u - coef["Y2"]) * v,
                         (coef["Frv0"] + coef["Frvu"] * u) * v + (coef["Frr0"] + coef["Frru"] * u) * r])
        worst = max(worst, float(np.max(np.abs(nd - comp))))
    check("eq. (3d)-(3f) + Appendix I (docs/ERRATA.md) vs M^-1(-C nu - D nu)", worst, 1e-12)
    # Eq. (5) with l r^2: d/dt of (xi3, xi4) by finite differences of the plant.
    st = np.array([1.0, 2.0, 0.7, 1.2, -0.3, 0.4])
    fz = np.array([3.0, 0.1])

    def xi_v(s):
        c, sn = math.cos(s[2]), math.sin(s[2])
        return np.array([s[3] * c - s[4] * sn - s[5] * HAND_DISTANCE_M * sn,
                         s[3] * sn + s[4] * c + s[5] * HAND_DISTANCE_M * c])
    hstep = 1e-6
    fd = (xi_v(st + hstep * loop["plant_rhs"](st, fz)) - xi_v(st - hstep * loop["plant_rhs"](st, fz))) / (2 * hstep)
    u, v, r, c, sn = st[3], st[4], st[5], math.cos(st[2]), math.sin(st[2])
    F_u = (coef["m22"] * v + coef["m23"] * r) * r / coef["m11"] - coef["d11"] / coef["m11"] * u
    F_r = (coef["Frv0"] + coef["Frvu"] * u) * v + (coef["Frr0"] + coef["Frru"] * u) * r
    tau = loop["g"] @ fz
    a = np.array([F_u - v * r - HAND_DISTANCE_M * r * r + tau[0],
                  u * r + (-coef["X1"] * u + coef["X2"]) * r + (-coef["Y1"] * u - coef["Y2"]) * v
                  + HAND_DISTANCE_M * (F_r + tau[2])])
    eq5 = np.array([[c, -sn], [sn, c]]) @ a
    check("eq. (5)/(8) with l r^2 vs finite difference of (6e),(6f)", float(np.max(np.abs(fd - eq5))), 1e-7)

    state0 = initial_state()

    # --- (4) solve_ivp on the continuous closed loop, checked against the reference --------------
    ref_names, ref = load_reference(args.reference)
    t_ref = ref[:, 0]
    t_np_end = n_np * DT_S
    t_eval = np.union1d(t_ref, [t_np_end])
    z0 = np.concatenate((state0, np.zeros(2)))
    ivp_opts = dict(method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t_eval)
    # warm-up (imports, first-call overhead) on a short span
    solve_ivp(loop["rhs_continuous"], (0.0, 1.0), z0, method="DOP853", rtol=1e-12, atol=1e-12)
    ivp_best, ivp_times, sol = timed(
        lambda: solve_ivp(loop["rhs_continuous"], (0.0, DURATION_S), z0, **ivp_opts),
        args.numpy_repeats)
    if not sol.success:
        print(f"solve_ivp failed: {sol.message}", file=sys.stderr)
        return 1
    ivp_at = {round(t, 9): sol.y[:, i] for i, t in enumerate(sol.t)}
    ivp_rows = np.array([ivp_at[round(t, 9)] for t in t_ref])
    # the CSV columns from the continuous solution
    hx = ivp_rows[:, 0] + HAND_DISTANCE_M * np.cos(ivp_rows[:, 2])
    hy = ivp_rows[:, 1] + HAND_DISTANCE_M * np.sin(ivp_rows[:, 2])
    taus = []
    for t, z in zip(t_ref, ivp_rows):
        e = loop["hand_error"](t, z[:6])
        taus.append(loop["control"](t, z[:6], e, z[6:]) / loop["f_per_tau"])
    taus = np.array(taus)
    mine = {"t": t_ref, "x": ivp_rows[:, 0], "y": ivp_rows[:, 1], "psi": ivp_rows[:, 2],
            "u_r": ivp_rows[:, 3], "v_r": ivp_rows[:, 4], "r": ivp_rows[:, 5], "hx": hx, "hy": hy,
            "eI_x": ivp_rows[:, 6], "eI_y": ivp_rows[:, 7], "tau_u": taus[:, 0], "tau_r": taus[:, 1]}
    dev = {n: float(np.max(np.abs(mine[n] - ref[:, j]))) for j, n in enumerate(ref_names) if n != "t"}
    state_cols = ("x", "y", "psi", "u_r", "v_r", "r", "hx", "hy")
    dev_state = max(dev[n] for n in state_cols)
    # the integral states are O(800): compare them relative to their size
    dev_int_rel = max(dev[n] / max(1.0, float(np.max(np.abs(ref[:, ref_names.index(n)]))))
                      for n in ("eI_x", "eI_y"))
    dev_tau = max(dev["tau_u"], dev["tau_r"])
    worst_col = max(dev, key=dev.get)
    check(f"solve_ivp vs reference CSV, {len(t_ref)} rows: max |dev| x,y,psi,u_r,v_r,r,hx,hy",
          dev_state, 1e-6)
    check("solve_ivp vs reference CSV: max |dev|/scale eI_x, eI_y", dev_int_rel, 1e-6)
    check("solve_ivp vs reference CSV: max |dev| tau_u, tau_r", dev_tau, 1e-6)

    ivp_end = sol.y[:6, -1]
    U_d = math.hypot(U_D - CURRENT[0], CURRENT[1])
    crab = math.atan2(-CURRENT[1], U_D - CURRENT[0])
    ss_dev = max(abs(ivp_end[2] - crab), abs(ivp_end[3] - U_d), abs(ivp_end[4]), abs(ivp_end[5]))
    check("solve_ivp at 600 s vs Theorem 1 steady state (psi=crab, u_r=U_d, v_r=r=0)", ss_dev, 1e-5)
    ki_kv = np.array(KI) / np.array(KV)
    cur_est = ki_kv * sol.y[6:, -1]
    check("current estimate kI*int(e)/kv at 600 s vs V (docs/ERRATA.md item 5)",
          float(np.max(np.abs(cur_est - np.array(CURRENT)))), 1e-4)

    # --- (3) the NumPy hold loop --------------------------------------------------------------
    loop["run_hold"](state0, DT_S, 50)          # warm-up
    np_best, np_times, np_states = timed(lambda: loop["run_hold"](state0, DT_S, n_np),
                                         args.numpy_repeats)
    np_end = np_states[-1]
    # Hold (zero-order hold, trapezoid integral) vs continuous: O(dt) apart.
    ivp_at_np = ivp_at[round(t_np_end, 9)][:6]
    hold_vs_cont_np = float(np.max(np.abs(np_end - ivp_at_np)))
    # Measured on the whole run: the largest gap, in r at t ~ 1 s, is 2.5 dt, and it halves with dt
    # (first order: the zero-order hold); by 600 s the transient has died and the gap is ~1e-8.
    tol_hold = 5.0 * DT_S
    check(f"NumPy hold vs continuous at t = {t_np_end:g} s (O(dt), tol 5 dt)", hold_vs_cont_np,
          tol_hold)
    if n_np == n_total:
        check("NumPy hold psi at 600 s vs crab angle (O(dt))", abs(np_end[2] - crab), DT_S)

    # --- (1), (2) handpos ---------------------------------------------------------------------
    results = {}
    hp_info = {}
    if hp is not None:
        vessel = hp.Vessel.lauv()
        line = hp.Line((0.0, 0.0), 0.0, U_D)

        def make_sim():
            ctrl = hp.Controller(vessel, line, hand_distance_m=HAND_DISTANCE_M, kp=KP, kv=KV,
                                 ki=KI, mode="tracking")
            return hp.Simulator(vessel, ctrl, CURRENT, state0, dt_s=DT_S, sampling="hold")

        # the same model?
        hp_model_dev = max(float(np.max(np.abs(np.asarray(vessel.mass) - m_p))),
                           float(np.max(np.abs(np.asarray(vessel.damping) - d_p))),
                           float(np.max(np.abs(np.asarray(vessel.actuation) - b_p))),
                           abs(vessel.pivot_offset_m - x_p))
        check("handpos Vessel.lauv() (M, D, B, x_P at pivot) vs this script's model",
              hp_model_dev, 1e-12)
        ctrl0 = hp.Controller(vessel, line, hand_distance_m=HAND_DISTANCE_M, kp=KP, kv=KV, ki=KI,
                              mode="tracking")
        out0 = ctrl0.update(0.0, state0)
        tau0_np = loop["control"](0.0, state0, loop["hand_error"](0.0, state0), np.zeros(2)) \
            / loop["f_per_tau"]
        check("handpos Controller.update(0, x0) tau vs NumPy", float(np.max(np.abs(
            np.asarray(out0["tau"]) - tau0_np))), 1e-12)

        # Each timed call gets a fresh Simulator from make_sim (not timed), after one warm-up.
        # (1) run(): the full 600 s, recording every step
        def one_run(sim):
            return sim, sim.run(DURATION_S)
        one_run(make_sim())
        run_best, _, (run_sim, rec) = timed(one_run, args.repeats, setup=make_sim)
        run_end = np.asarray(run_sim.state, dtype=float)
        hp_info["run_samples"] = len(next(iter(rec.values())))
        if run_sim.steps != n_total:
            print(f"warning: Simulator.run({DURATION_S}) took {run_sim.steps} steps, "
                  f"expected {n_total}", file=sys.stderr)
        results["run"] = (n_total, run_best, args.repeats)

        # (1b) run() recording only the first and last samples: the Rust loop alone, so that
        # the cost of recording (mostly first touch of ~11 MB of fresh arrays) shows.
        def bare_run(sim):
            sim.run(DURATION_S, record_every=n_total)
        bare_run(make_sim())
        bare_best, _, _ = timed(bare_run, args.repeats, setup=make_sim)
        results["run_bare"] = (n_total, bare_best, args.repeats)

        # (2) step() from a Python loop, the full 600 s
        def step_loop(sim):
            for _ in range(n_total):
                sim.step()
            return sim
        step_loop(make_sim())
        step_best, _, step_sim = timed(step_loop, args.repeats, setup=make_sim)
        step_end = np.asarray(step_sim.state, dtype=float)
        results["step"] = (n_total, step_best, args.repeats)
        # the bare Python loop, for scale
        t0 = time.perf_counter()
        for _ in range(n_total):
            pass
        hp_info["empty_loop_ns"] = (time.perf_counter() - t0) / n_total * 1e9

        # agreement
        sim_n = make_sim()
        sim_n.run(t_np_end)
        hp_n = np.asarray(sim_n.state, dtype=float)
        scale = np.maximum(1.0, np.abs(np_end))
        check(f"handpos run() vs NumPy after {n_np} steps: max |dev|/max(1,|x|)",
              float(np.max(np.abs(hp_n - np_end) / scale)), 1e-9)
        check(f"handpos step() x{n_total} vs run() at 600 s: max |dev|/max(1,|x|)",
              float(np.max(np.abs(step_end - run_end) / np.maximum(1.0, np.abs(run_end)))), 1e-12)
        check("handpos run() vs continuous at 600 s (O(dt), tol 5 dt)",
              float(np.max(np.abs(run_end - ivp_end))), tol_hold)
        check("handpos run() psi at 600 s vs crab angle (O(dt))", abs(run_end[2] - crab), DT_S)
        hp_info["version"] = handpos_version(hp)
        hp_info["run_end"] = run_end

    results["numpy"] = (n_np, np_best, args.numpy_repeats)
    results["ivp"] = (n_total, ivp_best, args.numpy_repeats)

    # --- report -------------------------------------------------------------------------------
    labels = {
        "run": "(1) handpos Simulator.run()",
        "run_bare": "(1b) handpos Simulator.run(), no recording",
        "step": "(2) handpos Simulator.step() in a Python loop",
        "numpy": "(3) NumPy RK4 hold loop (Python for)",
        "ivp": "(4) scipy solve_ivp DOP853 (continuous)",
    }
    what = {
        "run": f"{n_total} steps = 600 s, recording every step",
        "run_bare": f"{n_total} steps = 600 s, record_every={n_total} (first and last sample)",
        "step": f"{n_total} calls = 600 s",
        "numpy": (f"{n_np} steps = first {t_np_end:g} s" if n_np < n_total else f"{n_np} steps = all 600 s")
        + ", recording every step",
        "ivp": f"600 s = {n_total} hold-step equivalents; {sol.nfev} RHS evals, rtol=atol=1e-12",
    }
    run_ns = results["run"][1] / results["run"][0] * 1e9 if "run" in results else None
    rows = []
    for key in ("run", "run_bare", "step", "numpy", "ivp"):
        if key not in results:
            continue
        n, best, reps = results[key]
        ns = best / n * 1e9
        ratio = f"{ns / run_ns:,.1f}" if run_ns else "n/a"
        rows.append((labels[key], what[key], reps, best, ns, 1e9 / ns, ratio))

    header = ("method", "what was timed", "repeats (best)", "total s", "ns/step", "steps/s",
              "cost / run()")
    table_md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for lab, wh, reps, best, ns, sps, ratio in rows:
        table_md.append(f"| {lab} | {wh} | {reps} | {best:.4f} | {ns:,.1f} | {fmt_rate(sps)} "
                        f"| {ratio} |")

    # targets
    verdicts = []
    if "run" in results:
        sps_run = 1e9 / run_ns
        verdicts.append(("Simulator.run() >= 5,000,000 steps/s incl. recording",
                         f"{fmt_rate(sps_run)} steps/s",
                         "met" if sps_run >= 5e6 else f"missed by {5e6 / sps_run:.2f} x"))
        step_ns = results["step"][1] / results["step"][0] * 1e9
        verdicts.append(("Simulator.step() from Python <= 1 us/call",
                         f"{step_ns:,.0f} ns/call",
                         "met" if step_ns <= 1000 else f"missed by {step_ns / 1000:.2f} x"))
        np_ns = results["numpy"][1] / results["numpy"][0] * 1e9
        speedup = np_ns / run_ns
        verdicts.append(("run() >= 300 x faster per step than the NumPy loop (3), same run",
                         f"{speedup:,.0f} x",
                         "met" if speedup >= 300 else f"missed by {300 / speedup:.2f} x"))
        verdicts.append(("(info) step() from Python vs the NumPy loop (3)",
                         f"{np_ns / step_ns:,.0f} x faster", "-"))
    else:
        verdicts.append(("all three targets", "-", "not measured (run with handpos built)"))

    mi = machine_info()
    now = _dt.datetime.now().astimezone()
    versions = (f"python {platform.python_version()} ({platform.python_implementation()}), "
                f"numpy {np.__version__}, scipy {scipy.__version__}, "
                f"handpos {hp_info.get('version', 'not available (--no-handpos)')}")
    machine = (f"{mi['cpu_model']}; {mi['logical_cpus']} logical CPUs"
               f" ({mi['usable_cpus']} usable), cpu cores (per socket): {mi['cores_per_socket']}; "
               f"{mi['platform']}")

    print()
    print(f"Machine:  {machine}")
    print(f"Versions: {versions}")
    print(f"Case: paper Sec. VII, hold sampling, dt = {DT_S} s, 600 s = {n_total} steps. "
          f"Best of the repeats; GC off while timing.")
    print()
    widths = [max(len(str(x)) for x in col) for col in zip(header, *[
        (r[0], r[1], str(r[2]), f"{r[3]:.4f}", f"{r[4]:,.1f}", fmt_rate(r[5]), r[6]) for r in rows])]
    line_fmt = "  ".join(f"{{:{'<' if i < 2 else '>'}{w}}}" for i, w in enumerate(widths))
    print(line_fmt.format(*header))
    for r in rows:
        print(line_fmt.format(r[0], r[1], str(r[2]), f"{r[3]:.4f}", f"{r[4]:,.1f}",
                              fmt_rate(r[5]), r[6]))
    if "empty_loop_ns" in hp_info:
        print(f"(the bare Python `for` loop costs {hp_info['empty_loop_ns']:.0f} ns/iteration "
              f"of the step() figure)")
    print(f"solve_ivp: {sol.nfev} RHS evaluations over 600 s "
          f"({ivp_best / sol.nfev * 1e6:.1f} us each, {sol.nfev / n_total:.2f} per hold step)")
    if "run_samples" in hp_info:
        print(f"run() returned {hp_info['run_samples']} samples per key")
    print()
    print("Targets:")
    for name, value, verdict in verdicts:
        print(f"  {name}: {value} -> {verdict}")
    print()
    print("Agreement checks:")
    for name, value, tol, ok in checks:
        print(f"  [{'ok' if ok else 'FAIL'}] {name}: {value:.3e} (tol {tol:.0e})")
    print("  reference CSV, max |dev| per column: "
          + ", ".join(f"{n} {dev[n]:.1e}" for n in dev) + f" (worst: {worst_col})")
    print(f"  end states at 600 s [x, y, psi, u_r, v_r, r]:")
    print(f"    solve_ivp   {np.array2string(ivp_end, precision=9, max_line_width=200)}")
    if "run_end" in hp_info:
        print(f"    run()       {np.array2string(hp_info['run_end'], precision=9, max_line_width=200)}")
        print(f"    step()      {np.array2string(step_end, precision=9, max_line_width=200)}")
    if n_np == n_total:
        print(f"    NumPy hold  {np.array2string(np_end, precision=9, max_line_width=200)}")
    else:
        print(f"    (NumPy hold timed and compared over the first {n_np} steps only; "
              f"--numpy-steps {n_total} for the whole run)")
    print(f"    crab angle {math.degrees(crab):.3f} deg; psi(600 s): continuous "
          f"{math.degrees(ivp_end[2]):.4f} deg" + (
              f", hold {math.degrees(hp_info['run_end'][2]):.4f} deg" if "run_end" in hp_info else
              (f", NumPy hold {math.degrees(np_end[2]):.4f} deg" if n_np == n_total else "")))
    all_ok = all(ok for *_, ok in checks)
    print()
    print("All agreement checks passed." if all_ok else "SOME AGREEMENT CHECKS FAILED.")

    if not args.no_record:
        cmd = " ".join(["python benches/compare.py", *(sys.argv[1:] if argv is None else argv)])
        section = [
            f"## {now.strftime('%Y-%m-%d %H:%M %Z')} — {mi['cpu_model']}, {mi['logical_cpus']} logical CPUs",
            "",
            f"- command: `{cmd}`",
            f"- machine: {machine}",
            f"- versions: {versions}",
            f"- case: paper Sec. VII, hold sampling, dt = {DT_S} s, 600 s = {n_total} steps; "
            f"best of the repeats, GC off while timing",
            "",
            *table_md,
            "",
            "Targets:",
            "",
            *[f"- {name}: {value}" + ("" if verdict == "-" else f" — **{verdict}**")
              for name, value, verdict in verdicts],
            "",
            "Agreement: " + ("all checks passed." if all_ok else "**SOME CHECKS FAILED.**"),
            "",
            *[f"- [{'ok' if ok else 'FAIL'}] {name}: {value:.2e} (tol {tol:.0e})"
              for name, value, tol, ok in checks],
            "",
        ]
        new_file = not args.results.exists()
        with open(args.results, "a", encoding="utf-8") as fh:
            if new_file:
                fh.write(RESULTS_HEADER)
            fh.write("\n".join(section) + "\n")
        print(f"Appended to {args.results}")
    return 0 if all_ok else 1


RESULTS_HEADER = """# Benchmark results: handpos versus plain NumPy and scipy

Append-only; one dated section per run, newest last, with the machine it ran on, so later runs
can be compared. Two scripts write them, from the repo root:

    .venv/bin/python benches/compare.py [--numpy-steps N] [--repeats R]   # needs the built package
    python3 benches/cargo_bench.py [--filter F] [--baseline REV] [--rounds N]

`cargo_bench.py` runs `cargo bench -p handpos-core --bench control_loop` and records criterion's
figures; with `--baseline REV` it also builds the bench at REV and runs the two in turn, so that
a speed-up is a ratio measured in one run.

`compare.py` runs the paper's case study (Sec. VII: LAUV at its pivot point, l = 1 m, kv = 10, kp = 0.5,
kI = 0.007, current (-0.05, 0.16) m/s; hold sampling, dt = 0.01 s, 600 s = 60,000 steps) as
(1) handpos `Simulator.run()`, (2) handpos `Simulator.step()` from a Python loop, (3) the same
equations in plain NumPy with RK4 and a Python loop (a prefix of `--numpy-steps` steps is timed),
(4) scipy `solve_ivp` DOP853 (rtol = atol = 1e-12) on the continuous closed loop, and checks that
they agree with each other and (4) with the independent reference
`crates/handpos-core/tests/data/case-study-reference.csv`.
"ns/step" is wall time per control step (for solve_ivp: per 0.01 s of simulated time);
"cost / run()" is the per-step cost divided by that of (1) (so 300 means 300 x slower than run()).

Targets (issue 4): `Simulator.run()` >= 5 million steps/s including recording;
`Simulator.step()` from Python <= 1 us per call; run() >= 300 x faster per step than (3); and in
`cargo bench`, one `closed_loop_step`, f64, hold, at most 100 ns.

"""


if __name__ == "__main__":
    sys.exit(main())
