#!/usr/bin/env python3
"""How much does one toss's F/T window say about the grasp? (numpy only)

For the tosses of one shard this prints
  1. F/T "chatter": tosses whose reading jumps by more than 5 N between consecutive 1 kHz
     samples (the in-hand contact solver's impulses), overall and per object;
  2. the release defect: object CoM velocity and angular velocity minus those of a rigid grasp
     (TCP twist carried to the CoM), for clean and chattering tosses;
  3. a classical payload identification: the held object's CoM in the sensor frame by least
     squares on tau' = c x f' - J alpha' - w' x (J w') + b over the window (the measured force
     serves as accelerometer; J and the torque bias b are fitted too), then the object's CoM from
     the combined one with the known gripper (0.9 kg at 6 cm) and the true object mass. Its error
     bounds what any model can read from F/T alone about the CoM offset, the term that dominates
     TossNet's position residual.

Usage: python3 experiments/ft_information.py DATA_DIR [SHARD_INDEX] [N_TOSSES]
"""
import json
import sys

import numpy as np


def quat_to_r(q):
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def skew(v):
    s = np.zeros(v.shape[:-1] + (3, 3))
    s[..., 0, 1], s[..., 0, 2] = -v[..., 2], v[..., 1]
    s[..., 1, 0], s[..., 1, 2] = v[..., 2], -v[..., 0]
    s[..., 2, 0], s[..., 2, 1] = -v[..., 1], v[..., 0]
    return s


def sym_times(v):
    """L(v) with J v = L(v) [Jxx Jxy Jxz Jyy Jyz Jzz] for symmetric J."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = np.zeros_like(x)
    return np.stack(
        [np.stack([x, y, z, o, o, o], -1), np.stack([o, x, o, y, z, o], -1), np.stack([o, o, x, o, y, z], -1)],
        -2,
    )


def slope(x, dt, half=10):
    """Local linear-fit derivative over +-half samples (NaN at the ends)."""
    k = np.arange(-half, half + 1) * dt
    w = k / np.sum(k * k)
    out = np.full_like(x, np.nan)
    for i in range(half, len(x) - half):
        out[i] = np.tensordot(w, x[i - half : i + half + 1], axes=(0, 0))
    return out


def com_from_ft(z, n, tcp_in_sensor_m):
    t = z["robot_t_s"][n].astype(float)
    pose = z["robot_pose"][n].astype(float)
    w = z["robot_twist"][n].astype(float)[:, 3:]
    r = quat_to_r(pose[:, 3:7])
    alpha = slope(w, np.median(np.diff(t)))
    ok = ~np.isnan(alpha[:, 0])
    wr = z["ft_wrench"][n].astype(float)
    wr = np.stack([np.interp(t, z["ft_t_s"][n].astype(float), wr[:, i]) for i in range(6)], 1)[ok]
    rt = np.transpose(r[ok], (0, 2, 1))
    al = np.einsum("nij,nj->ni", rt, alpha[ok])
    om = np.einsum("nij,nj->ni", rt, w[ok])
    a = np.zeros((len(wr), 3, 12))
    a[:, :, 0:3] = -skew(wr[:, :3])
    a[:, :, 3:9] = -(sym_times(al) + skew(om) @ sym_times(om))
    a[:, :, 9:12] = np.eye(3)
    x, *_ = np.linalg.lstsq(a.reshape(-1, 12), wr[:, 3:].reshape(-1), rcond=None)
    q = z["object_in_gripper_release"][n]
    c_true = q[:3] + quat_to_r(q[3:7]) @ z["com_in_object_m"][n] + np.array([0, 0, tcp_in_sensor_m])
    return x[:3], c_true


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    data = sys.argv[1]
    shard = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    count = int(sys.argv[3]) if len(sys.argv) > 3 else 200
    manifest = json.load(open(f"{data}/manifest.json"))
    robot = manifest["sim_config"]["robot"]
    z = np.load(f"{data}/shard_{shard:05d}.npz")
    ft = z["ft_wrench"].astype(float)
    chatter = np.abs(np.diff(ft[..., :3], axis=1)).max((1, 2)) > 5.0
    print(f"{data} shard {shard}: {len(chatter)} tosses, {chatter.mean():.0%} with a > 5 N step between F/T samples")
    for o in np.unique(z["object_id"]):
        s = z["object_id"] == o
        print(f"  {manifest['objects'][o].get('name', o):32s} {s.sum():4d} tosses, chatter {chatter[s].mean():4.0%}")

    p, tw = z["release_tcp_pose"][:, :3], z["release_tcp_twist"]
    c = z["release_com_world"]
    dv = np.linalg.norm(z["release_com_velocity_world"] - (tw[:, :3] + np.cross(tw[:, 3:], c - p)), axis=1)
    dw = np.linalg.norm(z["release_angular_velocity_world"] - tw[:, 3:], axis=1)
    for name, s in (("clean", ~chatter), ("chatter", chatter)):
        if s.any():
            print(
                f"release defect vs rigid grasp, {name:7s}: |dv| median/p90 {np.median(dv[s]):.4f}/{np.percentile(dv[s], 90):.4f} m/s,"
                f" |dw| median/p90 {np.median(dw[s]):.3f}/{np.percentile(dw[s], 90):.3f} rad/s"
            )

    count = min(count, len(chatter))
    mg, hg = robot["gripper_mass_kg"], np.array([0, 0, robot["gripper_mass_kg"] * robot["gripper_com_in_sensor_m"]])
    err = np.empty(count)
    for n in range(count):
        c_tot, c_true = com_from_ft(z, n, robot["tcp_in_sensor_m"])
        m = z["mass_kg"][n]
        err[n] = 1e3 * np.linalg.norm((c_tot * (mg + m) - hg) / m - c_true)
    ch = chatter[:count]
    print(f"object CoM from the F/T window (least squares), first {count} tosses: median error {np.median(err):.1f} mm;"
          f" clean {np.median(err[~ch]):.1f} mm, chatter {np.median(err[ch]) if ch.any() else float('nan'):.1f} mm")


if __name__ == "__main__":
    main()
