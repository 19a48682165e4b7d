"""The Python package end to end on a tiny dataset and a tiny model: the arrays equal the
shard numpy itself reads, the streaming predictor fed sample by sample equals the batched
prediction, and bad input is a one-line exception."""

import json

import numpy as np
import pytest

import tossnet


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp("data") / "M_s"
    tossnet.simulate("M_s", 24, d, seed=2, shard_size=24)
    return d


def test_load_dataset_matches_the_shard(data):
    arrays = tossnet.load_dataset(data, split="all")
    shard = np.load(data / "shard_00000.npz")
    assert arrays["robot_pose"].shape == (24, 501, 7)
    assert arrays["ft_wrench"].dtype == np.float32
    np.testing.assert_array_equal(arrays["robot_pose"], shard["robot_pose"])
    np.testing.assert_allclose(arrays["traj_pos"], shard["traj_pos"].astype(np.float32))
    np.testing.assert_array_equal(arrays["toss_index"], np.arange(24))
    test = tossnet.load_dataset(data, split="test")
    assert 0 < len(test["toss_index"]) < 24
    np.testing.assert_array_equal(arrays["robot_pose"][test["toss_index"]], test["robot_pose"])


def test_streaming_equals_batched(data, tmp_path):
    config = tossnet.default_config("tossnet")
    config["model"].update(encoder_hidden=8, embedding=8, decoder_hidden=8)
    config["window_s"] = 0.1
    config["optimizer"].update(batch_size=8, epochs=2, patience=2)
    cfg = tmp_path / "config.json"
    cfg.write_text(json.dumps(config))
    run = tmp_path / "run"
    loss = tossnet.train(data, run, model="tossnet", config=cfg)
    assert np.isfinite(loss)
    batched = tossnet.predict_dataset(run, data, split="test")
    test = tossnet.load_dataset(data, split="test")
    assert batched.shape == (len(test["toss_index"]), 60, 6)
    p = tossnet.Predictor(run)
    for i in range(len(test["toss_index"])):
        p.reset()
        for t, pose, twist in zip(test["robot_t_s"][i], test["robot_pose"][i], test["robot_twist"][i]):
            p.push_pose(t, pose)
            p.push_twist(t, twist)
        for t, w in zip(test["ft_t_s"][i], test["ft_wrench"][i]):
            p.push_ft(t, w)
        np.testing.assert_allclose(p.release(), batched[i], atol=1e-5)
    assert p.waypoint_times().shape == (60,)


def test_bad_input_is_a_one_line_error(data, tmp_path):
    with pytest.raises(RuntimeError) as e:
        tossnet.load_dataset(tmp_path / "nowhere")
    assert "nowhere" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ValueError, match="unknown preset 'X_s'"):
        tossnet.simulate("X_s", 1, tmp_path / "x")
    with pytest.raises(ValueError, match="unknown split"):
        tossnet.load_dataset(data, split="nope")
    with pytest.raises(RuntimeError):
        tossnet.Predictor(tmp_path / "no-run")


def test_lerobot_export_reads_back_with_pyarrow(data, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "lerobot"
    episodes, frames, fps = tossnet.export_lerobot(data, out)
    assert (episodes, fps) == (24, 100.0)
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["total_frames"] == frames and info["codebase_version"] == "v2.1"
    arrays = tossnet.load_dataset(data)
    t = pq.read_table(out / "data" / "chunk-000" / "episode_000005.parquet").to_pydict()
    state = np.asarray(t["observation.state"], dtype=np.float32)
    np.testing.assert_array_equal(state, arrays["sync"][5][:, :13])
    np.testing.assert_array_equal(np.asarray(t["observation.wrench"], dtype=np.float32),
                                  arrays["sync"][5][:, 13:])
    assert t["episode_index"] == [5] * len(t["timestamp"])


ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def test_simulate_another_arm_from_its_urdf(tmp_path):
    d = tmp_path / "irb"
    tossnet.simulate(
        "O_s",
        2,
        d,
        shard_size=2,
        config=ROOT / "experiments" / "irb1100.toml",
        robot=ROOT / "robots" / "abb_irb1100_4_058.urdf",
    )
    m = json.loads((d / "manifest.json").read_text())
    arm = m["sim_config"]["robot"]["arm"]
    assert arm["name"] == "abb_irb1100_4_058" and len(arm["joints"]) == 6
    assert tossnet.load_dataset(d)["traj_pos"].shape[0] == 2
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(ValueError) as e:
        tossnet.simulate("O_s", 1, tmp_path / "x", robot=bad)
    assert "bad.urdf" in str(e.value) and "\n" not in str(e.value)


def test_a_recording_session_round_trips_and_the_gripper_calibrates(data, tmp_path):
    # Simulated tosses as a real set-up would log them, imported back: the same robot stream,
    # the clocks estimated from the session, a load drop per toss.
    s = tmp_path / "session"
    assert tossnet.export_recording(data, s) == 24
    out = tmp_path / "imported"
    q = tossnet.import_recording(s / "robot.csv", s / "ft.csv", s / "mocap.csv",
                                 s / "gripper.csv", s / "import.toml", out)
    assert q["events"] == 24 and q["written"] >= 22
    assert q["clocks"]["ft"]["offset_from"] == "data"
    assert abs(q["clocks"]["ft"]["used"]["offset_s"] - 1234.0371) < 5e-4
    assert 0.009 < q["load_drop_delay_median_s"] < 0.012
    a, b = tossnet.load_dataset(data), tossnet.load_dataset(out)
    kept = [t["toss_index"] for t in q["tosses"] if t["toss_index"] is not None]
    written = [t["event"] for t in q["tosses"] if t["toss_index"] is not None]
    np.testing.assert_array_equal(b["robot_t_s"][kept], a["robot_t_s"][written])
    # The gripper from an excitation motion: the default 0.9 kg to a gram.
    e = tmp_path / "excitation"
    offset = tossnet.export_excitation(e, seed=1)
    c = tossnet.calibrate_tool(e / "robot.csv", e / "ft.csv", e / "import.toml", tmp_path / "cal")
    assert abs(c["tool"]["mass_kg"] - 0.9) < 1e-3
    np.testing.assert_allclose(c["bias"], offset, atol=2e-3)
    with pytest.raises(RuntimeError) as err:
        tossnet.import_recording(s / "robot.csv", s / "ft.csv", s / "mocap.csv",
                                 s / "nowhere.csv", s / "import.toml", tmp_path / "x")
    assert "nowhere.csv" in str(err.value) and not (tmp_path / "x").exists()
