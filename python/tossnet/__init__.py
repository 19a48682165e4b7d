"""tossnet from Python: simulate and load datasets as numpy arrays, train, predict, and stream
samples into the real-time predictor (Algorithm 1).

>>> import tossnet
>>> tossnet.simulate("M_s", 40, "data/demo")
>>> d = tossnet.load_dataset("data/demo", split="all")
>>> d["robot_pose"].shape          # (tosses, robot samples, 7)
"""

from __future__ import annotations

import json
import os
from typing import Dict, Optional

import numpy as np

from . import _native

__all__ = ["simulate", "load_dataset", "export_lerobot", "default_config", "train",
           "predict_dataset", "Predictor", "export_recording", "import_recording",
           "export_excitation", "calibrate_tool"]


def _array(pair, dtype) -> np.ndarray:
    data, shape = pair
    return np.frombuffer(data, dtype=dtype).reshape(shape)


def simulate(
    preset: str,
    n: int,
    out: os.PathLike | str,
    seed: int = 0,
    shard_size: int = 500,
    config: Optional[os.PathLike | str] = None,
    robot: Optional[os.PathLike | str] = None,
    base_link: Optional[str] = None,
    flange_link: Optional[str] = None,
) -> None:
    """Simulate `n` tosses of `preset` ("M_s", "G_s", "O_s" or "unseen") into directory `out`.

    `config`: a simulator configuration TOML (missing fields take defaults); `robot`: the arm's
    URDF instead of the built-in UR5, with `base_link` / `flange_link` as `tossnet simulate
    --robot` takes them (docs/robots.md)."""
    fs = lambda p: None if p is None else os.fspath(p)
    _native.simulate(preset, n, os.fspath(out), seed, shard_size, fs(config), fs(robot), base_link, flange_link)


def load_dataset(path: os.PathLike | str, split: str = "all") -> Dict[str, np.ndarray]:
    """The arrays the models read (float32, toss axis first; docs/dataset.md), for one split
    ("all", "train", "val" or "test"), plus `sync_t_s`, `traj_t_s` and `toss_index`."""
    raw = _native.load_dataset(os.fspath(path), split)
    out = {k: _array(v, "<f4") for k, v in raw.items() if k != "toss_index"}
    out["toss_index"] = _array(raw["toss_index"], "<f8").astype(np.int64)
    return out


def export_lerobot(data: os.PathLike | str, out: os.PathLike | str) -> tuple:
    """Export a dataset to a LeRobot-style layout (parquet episodes, meta/info.json) in `out`,
    which must not exist; (episodes, frames, fps)."""
    return tuple(_native.export_lerobot(os.fspath(data), os.fspath(out)))


def default_config(model: str = "tossnet") -> dict:
    """The default training configuration of `model` (a TossNet variant or a baseline), as a
    dict: change it, write it as JSON and pass the file to `train(config=...)`."""
    return json.loads(_native.default_config(model))


def train(data: os.PathLike | str, out: os.PathLike | str, model: str = "tossnet",
          config: Optional[os.PathLike | str] = None, epochs: Optional[int] = None,
          window_s: Optional[float] = None) -> float:
    """Train (or resume) `model` on `data` into run directory `out`; the best validation loss.
    `config` is a JSON file as a run writes it (RUN/config.json)."""
    cfg = None if config is None else os.fspath(config)
    return _native.train(os.fspath(data), os.fspath(out), model, cfg, epochs, window_s)


def predict_dataset(run: os.PathLike | str, data: os.PathLike | str, split: str = "test") -> np.ndarray:
    """A run's predictions for a split: [tosses, waypoints, 6] (CoM x, y, z [m]; mock-frame
    rotation vector [rad])."""
    return _array(_native.predict_dataset(os.fspath(run), os.fspath(data), split), "<f8")


def export_recording(data: os.PathLike | str, out: os.PathLike | str, seed: int = 0,
                     objects: Optional[os.PathLike | str] = None) -> int:
    """Write a simulated dataset as the recording session a real set-up logs (UR RTDE CSV,
    ATI Net F/T log, Motive CSV, Robotiq status log, import.toml, robot.toml) in `out`;
    the number of tosses. As `tossnet export-recording` with its defaults."""
    obj = None if objects is None else os.fspath(objects)
    return _native.export_recording(os.fspath(data), os.fspath(out), seed, obj)


def import_recording(robot: os.PathLike | str, ft: os.PathLike | str, mocap: os.PathLike | str,
                     gripper: os.PathLike | str, config: os.PathLike | str,
                     out: os.PathLike | str, objects: Optional[os.PathLike | str] = None) -> dict:
    """Import a recording session as a dataset in `out` (`tossnet import`,
    docs/real-robots.md): the quality report — the clocks estimated, and per release event
    the toss written or why it was rejected, its clock residuals and its F/T load drop."""
    obj = None if objects is None else os.fspath(objects)
    f = os.fspath
    return json.loads(_native.import_recording(f(robot), f(ft), f(mocap), f(gripper), f(config),
                                               f(out), obj))


def export_excitation(out: os.PathLike | str,
                      robot_description: Optional[os.PathLike | str] = None,
                      seed: int = 0) -> np.ndarray:
    """Write a simulated excitation session (no object in the hand) of a robot description
    (simulator TOML; its `robot.gripper_identified` is the gripper the sensor feels) into
    `out`; the sensor zero offset it was made with (Fx Fy Fz [N], Tx Ty Tz [N·m])."""
    rd = None if robot_description is None else os.fspath(robot_description)
    return np.asarray(_native.export_excitation(os.fspath(out), rd, seed))


def calibrate_tool(robot: os.PathLike | str, ft: os.PathLike | str, config: os.PathLike | str,
                   out: os.PathLike | str) -> dict:
    """Identify the gripper's mass, CoM, inertia and the F/T zero offset from an excitation
    recording (`tossnet calibrate-tool`); writes robot.toml, import.toml and calibration.json
    into `out` and returns the calibration."""
    f = os.fspath
    return json.loads(_native.calibrate_tool(f(robot), f(ft), f(config), f(out)))


class Predictor:
    """The streaming predictor of a trained run: push samples as they arrive (time stamps in
    seconds relative to the release, <= 0), then `release()`; `reset()` before the next toss."""

    def __init__(self, run_dir: os.PathLike | str):
        self._p = _native.Predictor(os.fspath(run_dir))

    def reset(self) -> None:
        self._p.reset()

    def set_grasp_width(self, width_m: float) -> None:
        self._p.set_grasp_width(float(width_m))

    def push_pose(self, t_s: float, pose) -> None:
        self._p.push_pose(float(t_s), [float(x) for x in pose])

    def push_twist(self, t_s: float, twist) -> None:
        self._p.push_twist(float(t_s), [float(x) for x in twist])

    def push_ft(self, t_s: float, wrench) -> None:
        self._p.push_ft(float(t_s), [float(x) for x in wrench])

    def release(self) -> np.ndarray:
        """[waypoints, 6]: CoM position [m] and mock-frame rotation vector [rad]."""
        return np.asarray(self._p.release(), dtype=np.float64)

    def waypoint_times(self) -> np.ndarray:
        return np.asarray(self._p.waypoint_times(), dtype=np.float32)
