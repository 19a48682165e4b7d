#!/usr/bin/env python3
"""Copy a dataset with its F/T streams tool-compensated offline (numpy only).

Every F/T sample becomes the reading minus the gripper's own gravity and inertial wrench,
predicted from the measured robot stream (acceleration: twist difference over 5 robot samples,
interpolated to the F/T time stamps); the synchronized stream's wrench columns are resampled
from it. This is the per-sample variant of what `tossnet train` does per 10 ms step with
`ft_compensation = "tool"` (crates/tossnet-model/src/data/compensation.rs); it lets a Python model,
or experiments/com_estimate.py, see the object's wrench alone.

Usage: python3 experiments/compensate_dataset.py SRC_DIR DST_DIR
"""
import json
import os
import shutil
import sys

import numpy as np

from ft_information import quat_to_r

G = np.array([0, 0, -9.81])

def gripper_reading(z, n, robot):
    t = z['robot_t_s'][n].astype(float)
    pose = z['robot_pose'][n].astype(float)
    tw = z['robot_twist'][n].astype(float)
    r = quat_to_r(pose[:, 3:7])
    # causal acceleration: difference over 10 ms, assigned to the midpoint
    k = 5
    dt = t[k:] - t[:-k]
    acc = (tw[k:] - tw[:-k]) / dt[:, None]
    tm = 0.5 * (t[k:] + t[:-k])
    ft_t = z['ft_t_s'][n].astype(float)
    def interp(x, tt, q):
        return np.stack([np.interp(q, tt, x[:, i]) for i in range(x.shape[1])], 1)
    a = interp(acc, tm, ft_t)
    twf = interp(tw, t, ft_t)
    # orientation: nearest robot sample (rotation changes slowly over 2 ms)
    idx = np.clip(np.searchsorted(t, ft_t), 0, len(t) - 1)
    rf = r[idx]
    m = robot['gripper_mass_kg']; rad = robot['gripper_radius_m']; l = robot['gripper_length_m']
    ixx = m * (3 * rad * rad + l * l) / 12; izz = 0.5 * m * rad * rad
    ib = np.diag([ixx, ixx, izz])
    r_tcp = np.array([0, 0, robot['gripper_com_in_sensor_m'] - robot['tcp_in_sensor_m']])
    s_tcp = np.array([0, 0, -robot['tcp_in_sensor_m']])
    rr = rf @ r_tcp; sr = rf @ s_tcp
    w = twf[:, 3:]; alpha = a[:, 3:]
    ag = a[:, :3] + np.cross(alpha, rr) + np.cross(w, np.cross(w, rr))
    fg = m * (ag - G)
    iw = rf @ ib @ np.transpose(rf, (0, 2, 1))
    tg = np.einsum('nij,nj->ni', iw, alpha) + np.cross(w, np.einsum('nij,nj->ni', iw, w))
    torque = tg + np.cross(rr - sr, fg)
    rt = np.transpose(rf, (0, 2, 1))
    return np.concatenate([np.einsum('nij,nj->ni', rt, -fg), np.einsum('nij,nj->ni', rt, -torque)], 1)

def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    src, dst = sys.argv[1], sys.argv[2]
    os.makedirs(dst, exist_ok=True)
    man = json.load(open(f'{src}/manifest.json'))
    robot = man['sim_config']['robot']
    shutil.copy(f'{src}/manifest.json', f'{dst}/manifest.json')
    for f in sorted(os.listdir(src)):
        if not f.startswith('shard_'):
            if f != 'manifest.json' and os.path.isfile(f'{src}/{f}'):
                shutil.copy(f'{src}/{f}', f'{dst}/{f}')
            continue
        z = np.load(f'{src}/{f}')
        d = {k: z[k] for k in z.files}
        ft = d['ft_wrench'].astype(np.float64)
        for n in range(ft.shape[0]):
            ft[n] -= gripper_reading(z, n, robot)
        d['ft_wrench'] = ft.astype(np.float32)
        # sync stream: resample compensated wrench onto the sync clock (last F/T sample at or before)
        st = d['sync_t_s'].astype(float)
        for n in range(ft.shape[0]):
            i = np.clip(np.searchsorted(d['ft_t_s'][n], st, side='right') - 1, 0, ft.shape[1] - 1)
            d['sync'][n, :, 13:19] = ft[n, i].astype(np.float32)
        tmp = f'{dst}/{f}.tmp.npz'
        np.savez(tmp, **d); os.replace(tmp, f'{dst}/{f}')
        print(f, flush=True)

if __name__ == '__main__':
    main()
