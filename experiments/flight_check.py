#!/usr/bin/env python3
"""Independent check of a dataset's ground-truth flight (numpy only).

From each toss's recorded release state (CoM, CoM velocity, object orientation, angular
velocity) and its inertia, the flight is integrated here with other code and another method
than the simulator's: translation in closed form, p0 + v0 t + g t^2 / 2; rotation by RK4 on
Euler's equations in the *body* frame, I w' = -w x I w, with the quaternion q' = q (x) (0, w)/2,
at a step of 1e-5 s (the simulator integrates in the world frame at 1e-4 s). Prints the largest
CoM and orientation differences against traj_pos / traj_object_quat over the valid waypoints.

Usage: python3 experiments/flight_check.py DATA_DIR [SHARD_INDEX] [N_TOSSES]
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


def main():
    d = sys.argv[1]
    shard = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    n = int(sys.argv[3]) if len(sys.argv) > 3 else None
    m = json.load(open(f"{d}/manifest.json"))
    if m["sim_config"]["flight"]["drag_per_m"] != 0:
        sys.exit("flight_check: datasets with drag are not covered")
    s = np.load(f"{d}/shard_{shard:05d}.npz")
    sl = slice(0, n)
    p0 = s["release_com_world"][sl]
    v0 = s["release_com_velocity_world"][sl]
    q = s["release_object_quat_world"][sl].copy()
    inertia = s["inertia_com_object_kg_m2"][sl]  # object axes
    inv = np.linalg.inv(inertia)
    # Body-frame angular velocity: w_b = R^T w.
    w = rot(q * np.array([1, -1, -1, -1]), s["release_angular_velocity_world"][sl])
    t_way = s["traj_t_s"]
    valid = s["traj_valid"][sl]
    pos, quat = s["traj_pos"][sl], s["traj_object_quat"][sl]

    def deriv(q, w):
        iw = np.einsum("nij,nj->ni", inertia, w)
        dw = np.einsum("nij,nj->ni", inv, -np.cross(w, iw))
        dq = 0.5 * qmul(q, np.concatenate([np.zeros((len(w), 1)), w], -1))
        return dq, dw

    h, t, j = 1e-5, 0.0, 0
    err_p, err_r = 0.0, 0.0
    steps = int(round(t_way[-1] / h))
    for k in range(1, steps + 1):
        k1q, k1w = deriv(q, w)
        k2q, k2w = deriv(q + 0.5 * h * k1q, w + 0.5 * h * k1w)
        k3q, k3w = deriv(q + 0.5 * h * k2q, w + 0.5 * h * k2w)
        k4q, k4w = deriv(q + h * k3q, w + h * k3w)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        w = w + h / 6 * (k1w + 2 * k2w + 2 * k3w + k4w)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        t = k * h
        if j < len(t_way) and abs(t - t_way[j]) < 0.5 * h:
            ok = valid[:, j]
            p = p0 + v0 * t + 0.5 * G * t * t
            dp = np.linalg.norm(p - pos[:, j], axis=1)[ok]
            dot = np.abs(np.sum(q * quat[:, j], axis=1)).clip(max=1.0)[ok]
            if dp.size:
                err_p = max(err_p, dp.max())
                err_r = max(err_r, (2 * np.arccos(dot)).max())
            j += 1
    print(
        f"{d} shard {shard}: {len(p0)} tosses, {int(valid.sum())} valid waypoints; largest difference "
        f"CoM {err_p:.2e} m, orientation {err_r:.2e} rad (independent RK4 at {h:g} s, body frame)"
    )


if __name__ == "__main__":
    main()
