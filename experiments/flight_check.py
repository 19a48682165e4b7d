#!/usr/bin/env python3
"""Independent check of a dataset's ground-truth flight (numpy only).

From each toss's recorded state when it left the hand (CoM, CoM velocity, object orientation,
angular velocity) and its inertia, the flight is integrated here with other code than the
simulator's: translation in closed form, p0 + v0 t + g t^2 / 2; rotation by RK4 on Euler's
equations with the full inertia tensor in the object frame, I w' = -w x I w, and the object's
quaternion q' = q (x) (0, w)/2, at a step of 1e-5 s (the simulator: principal axes, 1e-4 s).
Prints the largest CoM and orientation differences against traj_pos / traj_object_quat over the
valid waypoints.

Usage: python3 experiments/flight_check.py DATA_DIR [SHARD_INDEX] [N_TOSSES]
With the opening gripper (schema 2) the flight starts at separation_t_s from the separation_*
state, and only the waypoints after it are checked.
The simulator's flight has no drag by default; a dataset made with flight.drag_per_m > 0 is
refused.
"""
import json
import sys

import numpy as np

G = np.array([0.0, 0.0, -9.80665])


def qmul(a, b):
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        -1,
    )


def rot(q, v):
    """Rotate v by unit quaternion q (w, x, y, z)."""
    qv = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], -1)
    conj = q * np.array([1, -1, -1, -1])
    return qmul(qmul(q, qv), conj)[..., 1:]


def check(s, pre, idx, t0):
    """Largest CoM and orientation differences for tosses `idx`, whose flight starts at t0."""
    p0 = s[f"{pre}_com_world"][idx]
    v0 = s[f"{pre}_com_velocity_world"][idx]
    q = s[f"{pre}_object_quat_world"][idx].copy()
    inertia = s["inertia_com_object_kg_m2"][idx]  # object axes
    inv = np.linalg.inv(inertia)
    # Body-frame angular velocity: w_b = R^T w.
    w = rot(q * np.array([1, -1, -1, -1]), s[f"{pre}_angular_velocity_world"][idx])
    t_way = s["traj_t_s"]
    valid = s["traj_valid"][idx]
    pos, quat = s["traj_pos"][idx], s["traj_object_quat"][idx]

    def deriv(q, w):
        iw = np.einsum("nij,nj->ni", inertia, w)
        dw = np.einsum("nij,nj->ni", inv, -np.cross(w, iw))
        dq = 0.5 * qmul(q, np.concatenate([np.zeros((len(w), 1)), w], -1))
        return dq, dw

    h = 1e-5
    err_p, err_r, checked = 0.0, 0.0, 0
    j = int(np.searchsorted(t_way, t0 + 0.5 * h))  # first waypoint after the start
    steps = int(round((t_way[-1] - t0) / h))
    for k in range(1, steps + 1):
        k1q, k1w = deriv(q, w)
        k2q, k2w = deriv(q + 0.5 * h * k1q, w + 0.5 * h * k1w)
        k3q, k3w = deriv(q + 0.5 * h * k2q, w + 0.5 * h * k2w)
        k4q, k4w = deriv(q + h * k3q, w + h * k3w)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        w = w + h / 6 * (k1w + 2 * k2w + 2 * k3w + k4w)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        t = t0 + k * h
        if j < len(t_way) and abs(t - t_way[j]) < 0.5 * h:
            ok = valid[:, j]
            tau = t - t0
            p = p0 + v0 * tau + 0.5 * G * tau * tau
            dp = np.linalg.norm(p - pos[:, j], axis=1)[ok]
            dot = np.abs(np.sum(q * quat[:, j], axis=1)).clip(max=1.0)[ok]
            if dp.size:
                err_p = max(err_p, dp.max())
                err_r = max(err_r, (2 * np.arccos(dot)).max())
                checked += dp.size
            j += 1
    return err_p, err_r, checked


def main():
    d = sys.argv[1]
    shard = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    n = int(sys.argv[3]) if len(sys.argv) > 3 else None
    m = json.load(open(f"{d}/manifest.json"))
    if m["sim_config"]["flight"]["drag_per_m"] != 0:
        sys.exit("flight_check: datasets with drag are not covered")
    s = np.load(f"{d}/shard_{shard:05d}.npz")
    sl = slice(0, n)
    # The flight starts when the object leaves the hand: at t = 0, or (opening gripper,
    # schema 2) at separation_t_s from the separation_* state; earlier waypoints are in-hand.
    if "separation_t_s" in s.files:
        pre, t0_all = "separation", s["separation_t_s"][sl]
    else:
        pre, t0_all = "release", np.zeros(len(s["release_com_world"][sl]))
    err_p, err_r, checked = 0.0, 0.0, 0
    for t0 in np.unique(np.round(t0_all, 9)):
        idx = np.where(np.abs(t0_all - t0) < 1e-9)[0]
        ep, er, c = check(s, pre, idx + (sl.start or 0), t0)
        err_p, err_r, checked = max(err_p, ep), max(err_r, er), checked + c
    print(
        f"{d} shard {shard}: {len(t0_all)} tosses, {checked} waypoints in flight; largest difference "
        f"CoM {err_p:.2e} m, orientation {err_r:.2e} rad (independent RK4 at 1e-05 s, body frame)"
    )


if __name__ == "__main__":
    main()
