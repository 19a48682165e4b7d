"""Cramér–Rao bound of the held object's mass, independent of the Rust one (identify::bound).

    python3 experiments/crb_mass.py IDEAL REF [all|JSON-list-of-rows] [OUT.npy]

IDEAL: the ideal-sensor twin of REF (the same tosses, `--config experiments/ideal-sensors.toml`),
whose exact robot stream gives the true motion (cubic splines of the twist, every F/T sample of
the window); REF: the dataset whose sensor spec (white noise + quantization, bias prior) and
after-stream (unloaded samples past separation + 5 τ + 5 samples) the bound is for.
Prints the pooled median |error| of an estimator at the bound: at release, with the
after-stream, with 9 more unloaded samples, with 50 more (a 100 ms stream), the bias known;
and the mean / rms. Needs numpy and scipy. Used in docs/results/2026-12-24-mass-bound.md."""
import json, sys, numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation as Rot

ideal = sys.argv[1]; ref = sys.argv[2]
import glob
def load(d, keys):
    shards = [np.load(f) for f in sorted(glob.glob(d + '/shard_*.npz'))]
    return {k: np.concatenate([s[k] for s in shards]) for k in keys}
z = load(ideal, ['robot_t_s', 'robot_pose', 'robot_twist', 'ft_t_s', 'mass_kg'])
zr = load(ref, ['ft_after_t_s', 'separation_t_s'])
man = json.load(open(ref + '/manifest.json'))['sim_config']
sc = man['sensor']
sF = np.sqrt(sc['ft_noise_force_n']**2 + sc['ft_resolution_force_n']**2/12)
sT = np.sqrt(sc['ft_noise_torque_nm']**2 + sc['ft_resolution_torque_nm']**2/12)
bF, bT = sc['ft_bias_force_n'], sc['ft_bias_torque_nm']
s_in_tcp = np.array([0, 0, -man['robot']['tcp_in_sensor_m']])
g = np.array([0, 0, -9.80665])
which = json.loads(sys.argv[3]) if len(sys.argv) > 3 and sys.argv[3] != 'all' else None

def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])

def regressor(amg, w, al):
    # f = m amg + al x mc + w x (w x mc);  tau = I al + w x I w + mc x amg (I about origin)
    A = np.zeros((6, 10))
    A[:3, 0] = amg
    A[:3, 1:4] = skew(al) + skew(w) @ skew(w)
    A[3:, 1:4] = -skew(amg)
    # I = [xx, xy, xz, yy, yz, zz]
    def L(v):
        x, y, zz = v
        return np.array([[x, y, zz, 0, 0, 0], [0, x, 0, y, zz, 0], [0, 0, x, 0, y, zz]])
    A[3:, 4:] = L(al) + skew(w) @ L(w)
    return A

rows = []
n = len(z['mass_kg'])
idx = range(n) if which is None else which
out = []
for i in idx:
    t = z['robot_t_s'][i].astype(float); P = z['robot_pose'][i].astype(float); V = z['robot_twist'][i].astype(float)
    sv = CubicSpline(t, V[:, :3]); sw = CubicSpline(t, V[:, 3:])
    tf = z['ft_t_s'][i].astype(float)
    tf = tf[(tf > t[0] + 0.01) & (tf < t[-1])]
    q = CubicSpline(t, P[:, 3:])(tf)  # wxyz
    R = Rot.from_quat(np.c_[q[:, 1:], q[:, :1]]).as_matrix()
    a = sv(tf, 1); w = sw(tf); al = sw(tf, 1)
    J = np.zeros((16, 16))
    WF = np.diag([1/sF**2]*3 + [1/sT**2]*3)
    for k in range(len(tf)):
        Rt = R[k].T
        r = R[k] @ s_in_tcp
        a_s = a[k] + np.cross(al[k], r) + np.cross(w[k], np.cross(w[k], r))
        A = regressor(Rt @ (a_s - g), Rt @ w[k], Rt @ al[k])
        H = np.c_[A, np.eye(6)]
        J += H.T @ WF @ H
    Jr = J.copy()
    prior = np.r_[np.zeros(10), [1/bF**2]*3, [1/bT**2]*3]
    Jr += np.diag(prior)
    # unloaded after-stream: samples after separation + 5 tau + 5-sample detection
    ta = zr['ft_after_t_s'][i].astype(float)
    nu = int(np.sum(ta > zr['separation_t_s'][i] + 5*0.0008 + 0.005))
    def after(nn):
        Ja = Jr.copy(); Ja[10:13, 10:13] += np.eye(3)*nn/sF**2; Ja[13:, 13:] += np.eye(3)*nn/sT**2
        return Ja
    Ja = after(nu)
    m = z['mass_kg'][i]
    extra = [np.sqrt(np.linalg.inv(after(nu + e))[0, 0])/m for e in (9, 50, 100000)]
    s_rel = np.sqrt(np.linalg.inv(Jr)[0, 0])/m
    s_after = np.sqrt(np.linalg.inv(Ja)[0, 0])/m
    s_known = np.sqrt(np.linalg.inv(J[:10, :10])[0, 0])/m
    out.append((i, m, s_rel, s_after, s_known, nu, *extra))
out = np.array(out)
rng = np.random.default_rng(0)
def med(s):
    return np.mean([np.median(np.abs(rng.normal(0, s))) for _ in range(200)])
print('tosses', len(out), 'median mass g %.1f' % (1000*np.median(out[:, 1])), 'median unloaded samples', np.median(out[:, 5]))
print('CRB median |mass err|: at release %.3f %%, with after-stream %.3f %%, bias known %.3f %%' % (100*med(out[:, 2]), 100*med(out[:, 3]), 100*med(out[:, 4])))
print('after-stream +9 samples %.3f %%, +50 (100 ms) %.3f %%, bias exact %.3f %%' % tuple(100*med(out[:, j]) for j in (6, 7, 8)))
np.save(sys.argv[4] if len(sys.argv)>4 else '/tmp/crb.npy', out)
for j,name in ((2,'release'),(3,'after'),(4,'bias known')):
    print('  %s: mean|e| %.3f %%  rms %.3f %%' % (name, 100*0.7979*out[:,j].mean(), 100*np.sqrt((out[:,j]**2).mean())))
