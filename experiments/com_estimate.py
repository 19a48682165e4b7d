#!/usr/bin/env python3
"""What a known CoM offset is worth, and what a naive F/T estimate of it gives (numpy only).

For every second toss of shards 0 and 1 of DATA_DIR this predicts the CoM trajectory as the
ballistic guess from the last robot sample plus the CoM offset c in the gripper carried rigidly
to release (p(t) = p0 + R0 c + (v + w x R0 c) t + g t^2 / 2: the CoM itself flies ballistically)
and prints the position ADE for three choices of c:
  ball  - c = 0 (the ballistic guess, TossNet's zero residual);
  cest  - c from least squares on tau = c x f over the F/T window (the sensor-frame wrench; run
          it on a dataset whose F/T is tool-compensated, i.e. the object's wrench alone, e.g.
          one rewritten by experiments/compensate_dataset.py);
  ctrue - the true c (from object_in_gripper_release and com_in_object_m).
and two that show what each part of c is worth:
  nocarry - the true c, but without the carry term w x R0 c in the velocity (what a model that
            gets c right but not its product with the release w would reach; the "carried"
            residual frame removes the need for that product);
  across  - only the part of the true c across the gravity direction at the window's start (the
            part a static F/T reading shows), the along part at its mean over the tosses.
The gap between ctrue and the trained models is what proprioception leaves to learn.

Usage: python3 experiments/com_estimate.py DATA_DIR
"""
import json
import sys

import numpy as np

from ft_information import quat_to_r, skew

G = np.array([0, 0, -9.81])


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    ds = sys.argv[1]
    robot = json.load(open(f"{ds}/manifest.json"))["sim_config"]["robot"]
    res = {"ball": [], "cest": [], "ctrue": [], "nocarry": [], "across": []}
    cerr = []
    rows = []
    for sh in (0, 1):
        z = np.load(f"{ds}/shard_{sh:05d}.npz")
        t_wp = z["traj_t_s"]
        for n in range(0, len(z["toss_index"]), 2):
            ft = z["ft_wrench"][n].astype(float)
            f, tau = ft[:, :3], ft[:, 3:]
            c_s, *_ = np.linalg.lstsq(-skew(f).reshape(-1, 3), tau.reshape(-1), rcond=None)
            c_est = c_s - np.array([0, 0, robot["tcp_in_sensor_m"]])
            q = z["object_in_gripper_release"][n]
            c_true = q[:3] + quat_to_r(q[3:7]) @ z["com_in_object_m"][n]
            cerr.append(np.linalg.norm(c_est - c_true))
            pose = z["robot_pose"][n][-1].astype(float)
            tw = z["robot_twist"][n][-1].astype(float)
            v, w = tw[:3], tw[3:]
            p0 = pose[:3] - v * float(z["robot_t_s"][n][-1])
            r0 = quat_to_r(pose[3:7])
            valid, truth = z["traj_valid"][n], z["traj_pos"][n]
            up = quat_to_r(z["robot_pose"][n][0, 3:7].astype(float)).T @ np.array([0, 0, 1.0])
            rows.append((c_true, c_est, up, p0, r0, v, w, t_wp, valid, truth))
    along_mean = np.mean([r[0] @ r[2] for r in rows])
    for c_true, c_est, up, p0, r0, v, w, t_wp, valid, truth in rows:
        c_across = c_true - (c_true @ up - along_mean) * up
        for key, c, carry in (("ball", np.zeros(3), 1), ("cest", c_est, 1), ("ctrue", c_true, 1),
                              ("nocarry", c_true, 0), ("across", c_across, 1)):
            rc = r0 @ c
            pred = p0 + rc + np.outer(t_wp, v + carry * np.cross(w, rc)) + 0.5 * np.outer(t_wp**2, G)
            res[key].append(np.linalg.norm(pred - truth, axis=1)[valid].mean())
    print(f"{ds}: CoM-in-gripper least-squares error median/p90 "
          f"{np.median(cerr) * 1e3:.1f}/{np.percentile(cerr, 90) * 1e3:.1f} mm")
    for k, v in res.items():
        print(f"  c = {k:7s}: position ADE {np.mean(v):.4e} m ({len(v)} tosses)")


if __name__ == "__main__":
    main()
