#!/usr/bin/env python3
"""PyBullet peer of tossnet's in-hand phase: the same toss, timed side by side.

`tossnet bench sim` writes one toss (the realised TCP trajectory at the physics rate, the held
box, the grasp and the grip force) to a JSON file and runs this script on it. The script builds
the same scene the way a PyBullet user would -- a gripper whose base carries the fixed pad and
whose one link is the finger on a prismatic joint, pushed by the grip force (TORQUE_CONTROL,
the default velocity motor switched off), the box between the pads, Coulomb friction, default
solver settings, the default linear and angular damping zeroed -- and drives the gripper along
the trajectory with a fixed constraint updated every step. It only times the stepping loop;
it also prints the box's state at release against the rigid carry of the TCP twist (finite
differences of the trajectory), for information.

Usage: python3 bench/pybullet_toss.py TOSS.json [--reps 5]
The last line is `JSON: {...}` with the median seconds per toss and the release defect.
"""
import argparse
import json
import statistics
import sys
import time

try:
    import pybullet as p
except ImportError:  # the Rust side reports the peer as skipped
    sys.exit("pybullet is not installed (pip install pybullet)")


def quat_xyzw(q):
    """(qw, qx, qy, qz) -> PyBullet's (x, y, z, w)."""
    return [q[1], q[2], q[3], q[0]]


def build(toss):
    p.resetSimulation()
    p.setGravity(0, 0, -9.80665)
    p.setPhysicsEngineParameter(fixedTimeStep=toss["dt_s"])
    px, pt, pz = toss["pad_half_extents_m"]
    half_w = 0.5 * toss["grasp_width_m"]
    pose0 = toss["tcp_pose"][0]
    # Base: the hand (origin at the TCP) with the fixed pad at y = -w/2 - t/2; link 0: the
    # finger, its pad at y = +w/2 + t/2, on a prismatic joint along y.
    fixed_pad = p.createCollisionShape(p.GEOM_BOX, halfExtents=[px, pt, pz], collisionFramePosition=[0, -(half_w + pt), 0])
    pad = p.createCollisionShape(p.GEOM_BOX, halfExtents=[px, pt, pz])
    gripper = p.createMultiBody(
        baseMass=1.0,
        baseCollisionShapeIndex=fixed_pad,
        basePosition=pose0[:3],
        baseOrientation=quat_xyzw(pose0[3:]),
        baseInertialFramePosition=[0, 0, 0],
        linkMasses=[toss["finger_mass_kg"]],
        linkCollisionShapeIndices=[pad],
        linkVisualShapeIndices=[-1],
        linkPositions=[[0, half_w + pt, 0]],
        linkOrientations=[[0, 0, 0, 1]],
        linkInertialFramePositions=[[0, 0, 0]],
        linkInertialFrameOrientations=[[0, 0, 0, 1]],
        linkParentIndices=[0],
        linkJointTypes=[p.JOINT_PRISMATIC],
        linkJointAxis=[[0, 1, 0]],
    )
    hold = p.createConstraint(gripper, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pose0[:3])
    p.setJointMotorControl2(gripper, 0, p.VELOCITY_CONTROL, force=0)
    box = p.createCollisionShape(p.GEOM_BOX, halfExtents=toss["box_half_extents_m"])
    g = toss["grasp_object_in_gripper"]
    obj_pos, obj_orn = p.multiplyTransforms(pose0[:3], quat_xyzw(pose0[3:]), g[:3], quat_xyzw(g[3:]))
    obj = p.createMultiBody(baseMass=toss["mass_kg"], baseCollisionShapeIndex=box, basePosition=obj_pos, baseOrientation=obj_orn)
    for body, link in [(gripper, -1), (gripper, 0), (obj, -1)]:
        p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, lateralFriction=1.0)
    p.changeDynamics(obj, -1, lateralFriction=toss["friction"])
    return gripper, hold, obj


def run(toss):
    gripper, hold, obj = build(toss)
    grip = toss["grip_force_n"]
    poses = toss["tcp_pose"]
    t0 = time.perf_counter()
    for pose in poses[1:]:
        p.changeConstraint(hold, pose[:3], quat_xyzw(pose[3:]), maxForce=1e5)
        p.setJointMotorControl2(gripper, 0, p.TORQUE_CONTROL, force=-grip)
        p.stepSimulation()
    seconds = time.perf_counter() - t0
    v, w = p.getBaseVelocity(obj)
    return seconds, v, w


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("toss")
    ap.add_argument("--reps", type=int, default=5)
    a = ap.parse_args()
    toss = json.load(open(a.toss))
    p.connect(p.DIRECT)
    runs = [run(toss) for _ in range(max(1, a.reps))]
    secs = [r[0] for r in runs]
    _, v, w = runs[-1]
    dt = toss["dt_s"]
    # The TCP twist at release from the last two poses (the box's CoM is where the grasp puts it).
    (x1, x0) = (toss["tcp_pose"][-1][:3], toss["tcp_pose"][-2][:3])
    v_tcp = [(b - c) / dt for b, c in zip(x1, x0)]
    dv = sum((a_ - b) ** 2 for a_, b in zip(v, v_tcp)) ** 0.5
    med = statistics.median(secs)
    steps = len(toss["tcp_pose"]) - 1
    print(f"PyBullet {p.getAPIVersion()}: {steps} steps of {dt * 1e3:.1f} ms in {med * 1e3:.1f} ms median of {len(secs)} "
          f"(min {min(secs) * 1e3:.1f}); box at release {dv * 1e3:.1f} mm/s off the TCP velocity")
    print("JSON: " + json.dumps({"seconds_per_toss": med, "steps": steps, "release_dv_m_s": dv}))


if __name__ == "__main__":
    main()
