#!/usr/bin/env python3
"""How well the release state and the inertia must be known for a given orientation error.

The flight's rotation is torque-free (Euler's equations), so the orientation error of any
predictor is bounded below by what it does not know of the object's angular velocity at release
and of its inertia. For the tosses of the given shards this script integrates Euler's equations
(RK4, 20 substeps per 10 ms waypoint) from the recorded release state, checks that against the
recorded flight, then changes one input at a time and prints the rooted orientation ADE
(geodesic angle, RMS over the valid waypoints, mean over tosses) as a Markdown table, for all
tosses and split by how anisotropic the inertia is ((I_max - I_min) / I_max below or above 0.1:
the cubes and balls, whose rotation the ballistic guess already gets, and the rest).

Rows: an isotropic inertia (the ballistic guess of rotation: constant ω); the principal moments
scaled by 1 + N(0, p²) each; the principal axes turned by a fixed angle about a random axis; the
release ω off by a fixed amount in a random direction; and the release ω replaced by the
gripper's (the realised TCP ω, then the last measured robot sample), i.e. a predictor that knows
the inertia exactly but not the object's rotation relative to the hand at release.

Usage: python3 experiments/orientation_sensitivity.py DATA_DIR SHARD [SHARD ...]   (numpy only)
"""
import sys

import numpy as np

from ft_information import quat_to_r, skew

SUBSTEPS = 20


def expm(v):
    """Rotation matrix of rotation vectors v [..., 3] (Rodrigues)."""
    th = np.linalg.norm(v, axis=-1)[..., None, None]
    k = skew(v)
    safe = np.maximum(th, 1e-12)
    a = np.where(th > 1e-12, np.sin(th) / safe, 1.0)
    b = np.where(th > 1e-12, (1 - np.cos(th)) / safe**2, 0.5)
    return np.eye(3) + a * k + b * (k @ k)


def fly(r0, w0_world, inertia_body, t):
    """Body orientation at the times t (after release) of a torque-free body [N, n, 3, 3]."""
    inv = np.linalg.inv(inertia_body)

    def alpha(om):  # J dΩ/dt = (JΩ) × Ω
        return np.einsum("nij,nj->ni", inv, np.cross(np.einsum("nij,nj->ni", inertia_body, om), om))

    om = np.einsum("nji,nj->ni", r0, w0_world)  # body-frame angular velocity
    r, out, t_prev = r0.copy(), [], 0.0
    for tj in t:
        h = (tj - t_prev) / SUBSTEPS
        for _ in range(SUBSTEPS):
            k1 = alpha(om)
            k2 = alpha(om + 0.5 * h * k1)
            k3 = alpha(om + 0.5 * h * k2)
            k4 = alpha(om + h * k3)
            om_next = om + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            r = r @ expm(0.5 * h * (om + om_next))  # Ṙ = R[Ω]×, midpoint rate
            om = om_next
        t_prev = tj
        out.append(r.copy())
    return np.stack(out, 1)


def rooted_ade(r_pred, r_true, valid):
    m = np.einsum("...ij,...kj->...ik", r_pred, r_true)
    ang = np.arccos(np.clip((np.trace(m, axis1=-2, axis2=-1) - 1) / 2, -1, 1))
    return np.sqrt((ang**2 * valid).sum(1) / valid.sum(1))


def random_unit(rng, n):
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    data, shards = sys.argv[1], sys.argv[2:]
    keys = ["inertia_com_object_kg_m2", "release_object_quat_world",
            "release_angular_velocity_world", "release_tcp_twist", "traj_object_quat", "traj_valid"]
    cols = {k: [] for k in keys + ["last_twist"]}
    for s in shards:
        z = np.load(f"{data}/shard_{int(s):05d}.npz")
        for k in keys:
            cols[k].append(z[k])
        cols["last_twist"].append(z["robot_twist"][:, -1].astype(float))
        t = z["traj_t_s"]
    a = {k: np.concatenate(v) for k, v in cols.items()}
    r0 = quat_to_r(a["release_object_quat_world"])
    w0 = a["release_angular_velocity_world"]
    inertia = a["inertia_com_object_kg_m2"]
    r_true = quat_to_r(a["traj_object_quat"])
    valid = a["traj_valid"].astype(float)
    n = len(inertia)
    rng = np.random.default_rng(0)

    def score(w, j):
        return rooted_ade(fly(r0, w, j, t), r_true, valid)

    exact = score(w0, inertia)
    print(f"{n} tosses of {data}; Euler integration against the recorded flight: "
          f"max {exact.max():.1e} rad, mean |ω| at release {np.linalg.norm(w0, axis=1).mean():.2f} rad/s\n")
    moments, axes = np.linalg.eigh(inertia)
    iso = np.einsum("n,ij->nij", moments.mean(1), np.eye(3))
    rows = [("isotropic inertia (constant ω: the ballistic guess of rotation)", score(w0, iso))]
    for p in [0.01, 0.05, 0.1, 0.2]:
        scaled = moments * (1 + p * rng.normal(size=(n, 3)))
        j = np.einsum("nij,nj,nkj->nik", axes, scaled, axes)
        rows.append((f"principal moments × (1 + N(0, {p}²)) each", score(w0, j)))
    for deg in [1, 2, 5, 10]:
        q = expm(random_unit(rng, n) * np.deg2rad(deg))
        rows.append((f"principal axes turned {deg}°", score(w0, q @ inertia @ q.transpose(0, 2, 1))))
    for dw in [0.01, 0.03, 0.1, 0.3]:
        rows.append((f"release ω off by {dw} rad/s", score(w0 + dw * random_unit(rng, n), inertia)))
    rows.append(("release ω = realised TCP ω (exact inertia)", score(a["release_tcp_twist"][:, 3:], inertia)))
    rows.append(("release ω = last measured TCP ω (exact inertia)", score(a["last_twist"][:, 3:], inertia)))
    aniso = (moments[:, 2] - moments[:, 0]) / moments[:, 2]
    groups = {"all": np.ones(n, bool), "anisotropy < 0.1": aniso < 0.1, "anisotropy ≥ 0.1": aniso >= 0.1}
    groups = {g: m for g, m in groups.items() if m.any()}
    print("| changed input | " + " | ".join(f"{g} ({m.sum()}) [rad]" for g, m in groups.items()) + " |")
    print("|---|" + "---|" * len(groups))
    for name, v in rows:
        print(f"| {name} | " + " | ".join(f"{v[m].mean():.2e}" for m in groups.values()) + " |")
    slip = np.linalg.norm(w0 - a["release_tcp_twist"][:, 3:], axis=1)
    print(f"\n|ω_object − ω_TCP| at release: median {np.median(slip):.3f}, "
          f"p90 {np.percentile(slip, 90):.3f} rad/s")


if __name__ == "__main__":
    main()
