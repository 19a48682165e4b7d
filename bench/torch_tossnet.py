#!/usr/bin/env python3
"""PyTorch peer benchmark of TossNet, for side-by-side timing with the Rust implementation.

Mirrors crates/tossnet-model (data/features.rs, nn/model.rs, train/, predict/realtime.rs) closely enough
that the work per call is the same: same input features and sizes, same layers, same
autoregressive decoder, same masked loss and optimizer. It is a timing peer, not a second
implementation to train with (see bench/README.md for what is simplified).

Usage:
  python bench/torch_tossnet.py --data DIR [--threads 1] [--which train,infer,stream]
                                [--window 1.0] [--steps 20] [--variant tossnet|syn-tossnet]

Prints human-readable lines and, last, one line `JSON: {...}` with every median.
"""
import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

BIN_S = 0.01  # width of one input step (the 100 Hz grid), as features::BIN_S
OUT_DIM = 6  # displacement 3 + rotation vector 3 per waypoint
BATCH = 64  # training batch of TrainConfig
HIDDEN = 128  # encoder hidden, embedding and decoder hidden (TossNetConfig defaults)

# Modalities per variant, in input order (model::Variant::modalities), with feature widths.
DIMS = {"pose": 10, "twist": 7, "ft": 7, "sync": 21}
VARIANTS = {"tossnet": ["pose", "twist", "ft"], "syn-tossnet": ["pose", "twist", "ft", "sync"]}


# ---------------------------------------------------------------------------------------------
# Data and features (numpy only)
# ---------------------------------------------------------------------------------------------

STREAM_KEYS = ["robot_t_s", "robot_pose", "robot_twist", "ft_t_s", "ft_wrench", "sync_t_s",
               "sync", "traj_pos", "traj_rotvec", "traj_valid"]


def load_first_shard(data_dir):
    """The arrays of the dataset's first shard (one shard is plenty for timing; M_s has 20)."""
    manifest = json.loads((data_dir / "manifest.json").read_text())
    shards = manifest.get("shards") or [{"file": p.name} for p in sorted(data_dir.glob("shard_*.npz"))]
    if not shards:
        sys.exit(f"{data_dir}: no shard_*.npz")
    path = data_dir / shards[0]["file"]
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in STREAM_KEYS}
    first = shards[0].get("first_toss", 0)
    return manifest, arrays, first, path


def train_rows(data_dir, n, first):
    """Rows of the loaded shard in the dataset's train split (all rows if there is none)."""
    split = data_dir / "splits.npz"
    if split.exists():
        with np.load(split) as s:
            if "train" in s.files:
                rows = s["train"].astype(np.int64) - first
                rows = rows[(rows >= 0) & (rows < n)]
                if len(rows) >= 1:
                    return np.sort(rows)
    return np.arange(n)


def bin_of(t):
    """Bin of time stamps relative to release: round(-t / 10 ms), half away from zero like
    Rust's f64::round (np.rint rounds half to even). Computed in f64 from the f32 stamps."""
    return np.floor(-t.astype(np.float64) / BIN_S + 0.5).astype(np.int64)


def bin_stream(t, v, steps, mode):
    """Reduce one stream to `steps` 10 ms bins, oldest first (bins steps-1 … 0).

    t: [N, M] (or [M], shared by all tosses) time stamps, increasing; v: [N, M, D].
    mode 'last': the last sample of each bin and its stamp; 'mean': the mean of the bin's
    samples and stamps (features::BinMode). Samples older than the window are dropped, and an
    empty bin repeats the previous (older) step, like features::Binner. Returns values
    [N, steps, D] and stamps [N, steps].
    """
    n, m, d = v.shape
    t = np.broadcast_to(t, (n, m))
    col = (steps - 1) - bin_of(t)  # column in the oldest-first output
    keep = (col >= 0) & (col < steps)  # col < steps always holds for t <= 0
    rows = np.broadcast_to(np.arange(n)[:, None], (n, m))[keep]
    cols = col[keep]
    flat = rows * steps + cols
    if mode == "last":
        # Stamps increase, so the largest sample index in a bin is its last sample.
        idx = np.full(n * steps, -1, dtype=np.int64)
        np.maximum.at(idx, flat, np.broadcast_to(np.arange(m), (n, m))[keep])
        idx = idx.reshape(n, steps)
        filled = idx >= 0
        safe = np.where(filled, idx, 0)
        vals = np.take_along_axis(v, safe[:, :, None], axis=1)
        stamps = np.take_along_axis(t, safe, axis=1)
    else:
        count = np.bincount(flat, minlength=n * steps).reshape(n, steps)
        sums = np.zeros((n * steps, d), dtype=np.float64)
        np.add.at(sums, flat, v[keep].astype(np.float64))
        tsum = np.bincount(flat, weights=t[keep].astype(np.float64), minlength=n * steps)
        filled = count > 0
        c = np.maximum(count, 1)
        vals = (sums.reshape(n, steps, d) / c[:, :, None]).astype(np.float32)
        stamps = (tsum.reshape(n, steps) / c).astype(np.float32)
    if not filled[:, 0].all():
        # The Rust side rejects such a toss ("stream covers k of the 101 steps").
        bad = int(np.flatnonzero(~filled[:, 0])[0])
        sys.exit(f"toss row {bad}: stream starts after the window start")
    # Zero-order hold: every empty bin takes the nearest older filled bin.
    src = np.maximum.accumulate(np.where(filled, np.arange(steps)[None, :], 0), axis=1)
    vals = np.take_along_axis(vals, src[:, :, None], axis=1)
    stamps = np.take_along_axis(stamps, src, axis=1)
    return vals.astype(np.float32), stamps.astype(np.float32)


def rot6(q):
    """First two columns of the rotation matrix of quaternions (w x y z) [..., 4], in the order
    R00 R10 R20 R01 R11 R21 (features::rot6). Normalizes first, in f64, like nalgebra."""
    q = q.astype(np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y),
        2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x),
    ], axis=-1).astype(np.float32)


def build_features(a, window_s):
    """Un-normalized network inputs [N, steps, dim] per modality, for a window in seconds."""
    steps = int(round(window_s / BIN_S)) + 1
    pose, pt = bin_stream(a["robot_t_s"], a["robot_pose"], steps, "last")
    twist, tt = bin_stream(a["robot_t_s"], a["robot_twist"], steps, "last")
    ft, fteps = bin_stream(a["ft_t_s"], a["ft_wrench"], steps, "mean")
    sync, _ = bin_stream(a["sync_t_s"], a["sync"], steps, "last")
    return {
        "pose": np.concatenate([pose[..., :3], rot6(pose[..., 3:7]), pt[..., None]], -1),
        "twist": np.concatenate([twist, tt[..., None]], -1),
        "ft": np.concatenate([ft, fteps[..., None]], -1),
        "sync": np.concatenate([sync[..., :3], rot6(sync[..., 3:7]), sync[..., 7:19]], -1),
    }


def normalize(x, rows):
    """(x - mean) / std per last-axis feature, statistics over the training rows (std floored
    at 1e-6 like features::Normalizer, so constant features stay finite)."""
    flat = x[rows].reshape(-1, x.shape[-1]).astype(np.float64)
    mean, std = flat.mean(0), np.maximum(flat.std(0), 1e-6)
    return ((x - mean) / std).astype(np.float32)


def targets(a, rows):
    """Normalized [N, 60, 6] targets and the [N, 60] valid mask.

    Simplification: the absolute CoM position and rotation vector (traj_pos, traj_rotvec), not
    the Rust residuals over the ballistic guess. Same shape and normalization, so the same cost.
    """
    y = np.concatenate([a["traj_pos"], a["traj_rotvec"]], -1).astype(np.float32)
    return normalize(y, rows), a["traj_valid"].astype(np.float32)


# ---------------------------------------------------------------------------------------------
# Model
# ---------------------------------------------------------------------------------------------

class TossNet(nn.Module):
    """Per-modality LSTM encoders, tanh fusion, autoregressive LSTM decoder (nn/model.rs)."""

    def __init__(self, dims, hidden=HIDDEN, embedding=HIDDEN, dec_hidden=HIDDEN, waypoints=60):
        super().__init__()
        self.encoders = nn.ModuleList(nn.LSTM(d, hidden, batch_first=True) for d in dims)
        self.fusion = nn.Linear(hidden * len(dims), embedding)
        self.decoder = nn.LSTMCell(embedding + OUT_DIM, dec_hidden)
        self.head = nn.Linear(dec_hidden, OUT_DIM)
        self.waypoints = waypoints

    def encode(self, xs):
        """Each encoder over its whole [B, T, F] stream from a zero state: final hidden [B, H]."""
        return [enc(x)[1][0][-1] for enc, x in zip(self.encoders, xs)]

    def fuse(self, finals):
        return torch.tanh(self.fusion(torch.cat(finals, 1)))

    def decode(self, e):
        """60 waypoints [B, 60, 6]; each step is fed its own previous prediction (y_0 = 0),
        in training too (no teacher forcing), exactly as TossNet::decode."""
        b = e.shape[0]
        h = e.new_zeros(b, self.decoder.hidden_size)
        c = e.new_zeros(b, self.decoder.hidden_size)
        y = e.new_zeros(b, OUT_DIM)
        outs = []
        for _ in range(self.waypoints):
            h, c = self.decoder(torch.cat([e, y], 1), (h, c))
            y = self.head(h)
            outs.append(y)
        return torch.stack(outs, 1)

    def forward(self, xs):
        return self.decode(self.fuse(self.encode(xs)))


def masked_loss(pred, y, mask, w_p=1.0, w_o=1.0):
    """Eq. (4) as training::loss: squared errors over valid waypoints, position and rotation
    sums each divided by the number of valid waypoints in the batch."""
    m = mask.unsqueeze(-1)
    n = mask.sum()
    se = (pred - y).pow(2) * m
    return w_p * se[..., :3].sum() / n + w_o * se[..., 3:].sum() / n


def lstm_cell_of(lstm):
    """An nn.LSTMCell with the weights of a single-layer nn.LSTM, for one-sample stepping."""
    cell = nn.LSTMCell(lstm.input_size, lstm.hidden_size)
    cell.load_state_dict({"weight_ih": lstm.weight_ih_l0, "weight_hh": lstm.weight_hh_l0,
                          "bias_ih": lstm.bias_ih_l0, "bias_hh": lstm.bias_hh_l0})
    return cell


# ---------------------------------------------------------------------------------------------
# Timing
# ---------------------------------------------------------------------------------------------

def time_calls(fn, calls, warmup):
    """Seconds per call of fn() after `warmup` untimed calls."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def report(label, secs, unit):
    """Print median / min / p90 in `unit` ('ms' or 'us') and return the median."""
    k = 1e3 if unit == "ms" else 1e6
    s = sorted(x * k for x in secs)
    med = statistics.median(s)
    p90 = s[min(len(s) - 1, int(0.9 * len(s)))]
    print(f"  {label:<44} median {med:10.3f} {unit}   min {s[0]:10.3f}   p90 {p90:10.3f}"
          f"   (n={len(s)})")
    return med


def bench_train(arrays, rows, mods, window_s, steps, seed):
    """One optimizer step (batch gather, forward, loss, backward, Adam) at batch 64."""
    feats = build_features(arrays, window_s)
    xs = [torch.from_numpy(normalize(feats[m], rows)) for m in mods]
    y, valid = (torch.from_numpy(v) for v in targets(arrays, rows))
    torch.manual_seed(seed)
    model = TossNet([DIMS[m] for m in mods])
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    gen = np.random.default_rng(seed)
    order = iter(())

    def next_batch():
        # Shuffled epochs over the training rows, like training::train; a short last batch is
        # skipped so every timed step has exactly 64 tosses (rows repeat if there are < 64).
        nonlocal order
        b = [next(order, None) for _ in range(BATCH)]
        if b[-1] is None:
            perm = gen.permutation(rows) if len(rows) >= BATCH else gen.choice(rows, BATCH)
            order = iter(perm.tolist())
            b = [next(order) for _ in range(BATCH)]
        return torch.tensor(b)

    def step():
        idx = next_batch()
        opt.zero_grad(set_to_none=True)
        loss = masked_loss(model([x[idx] for x in xs]), y[idx], valid[idx])
        loss.backward()
        opt.step()
        return loss

    secs = time_calls(step, steps, warmup=3)
    return secs, xs[0].shape[1], float(step().detach())


def bench_infer(arrays, rows, mods, window_s, calls):
    """Batch-1 full forward pass (encoders over the whole window + decoder), inference mode."""
    feats = build_features(arrays, window_s)
    xs = [torch.from_numpy(normalize(feats[m], rows))[:1] for m in mods]
    torch.manual_seed(0)
    model = TossNet([DIMS[m] for m in mods]).eval()
    with torch.inference_mode():
        return time_calls(lambda: model(xs), calls, warmup=20)


def bench_stream(mods, updates, releases):
    """The real-time path (predict/realtime.rs), batch 1, inference mode:
    - update: one LSTMCell step of every encoder on one (already normalized) sample each;
    - release: fusion of the encoders' hidden states + the 60 decoder steps."""
    torch.manual_seed(0)
    model = TossNet([DIMS[m] for m in mods]).eval()
    cells = [lstm_cell_of(enc).eval() for enc in model.encoders]
    xs = [torch.randn(1, DIMS[m]) for m in mods]
    zero = torch.zeros(1, HIDDEN)
    with torch.inference_mode():
        states = [(zero.clone(), zero.clone()) for _ in mods]

        def update():
            for k, (cell, x) in enumerate(zip(cells, xs)):
                states[k] = cell(x, states[k])

        def update_one(k):
            def f():
                states[k] = cells[k](xs[k], states[k])
            return f

        def release():
            return model.decode(model.fuse([h for h, _ in states]))

        all_secs = time_calls(update, updates, warmup=100)
        per = {m: time_calls(update_one(k), updates, warmup=100) for k, m in enumerate(mods)}
        rel = time_calls(release, releases, warmup=10)
    return all_secs, per, rel


# ---------------------------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, type=Path, help="dataset directory (manifest.json)")
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (default 1)")
    ap.add_argument("--which", default="train,infer,stream",
                    help="comma list of train, infer, stream (default all)")
    ap.add_argument("--window", type=float, default=1.0,
                    help="input window [s] for infer/stream and the first train run; train "
                         "also runs at 0.5 s (default 1.0)")
    ap.add_argument("--steps", type=int, default=20, help="timed training steps (default 20)")
    ap.add_argument("--infer-calls", type=int, default=200, help="timed batch-1 forwards")
    ap.add_argument("--stream-updates", type=int, default=2000, help="timed encoder updates")
    ap.add_argument("--releases", type=int, default=200, help="timed releases")
    ap.add_argument("--variant", choices=sorted(VARIANTS), default="tossnet")
    args = ap.parse_args()

    which = {w.strip() for w in args.which.split(",") if w.strip()}
    if not which <= {"train", "infer", "stream"}:
        ap.error(f"--which: unknown {sorted(which - {'train', 'infer', 'stream'})}")
    torch.set_num_threads(args.threads)
    try:  # only allowed before any parallel work; keeps inter-op pools out of the comparison
        torch.set_num_interop_threads(args.threads)
    except RuntimeError:
        pass
    mods = VARIANTS[args.variant]

    manifest, arrays, first, shard = load_first_shard(args.data)
    rec = manifest.get("sim_config", {}).get("sensor", {}).get("window_s", 1.0)
    windows = sorted({args.window, 0.5} if "train" in which else {args.window}, reverse=True)
    for w in windows:
        if not 0 < w <= rec + 1e-9:
            sys.exit(f"--window {w}: outside (0, {rec}] s, the window recorded in {args.data}")
    n = arrays["robot_t_s"].shape[0]
    rows = train_rows(args.data, n, first)

    print(f"torch {torch.__version__}  numpy {np.__version__}  python {platform.python_version()}"
          f"  threads {torch.get_num_threads()} (interop {torch.get_num_interop_threads()})")
    print(f"cpu: {platform.processor() or platform.machine()}, {os.cpu_count()} logical cores;"
          f" mkldnn {torch.backends.mkldnn.is_available()}")
    print(f"data: {shard} ({n} tosses, {len(rows)} train rows); variant {args.variant}"
          f" ({', '.join(mods)}), hidden {HIDDEN}")

    res = {"torch_version": torch.__version__, "threads": torch.get_num_threads(),
           "variant": args.variant}
    if "train" in which:
        print(f"train: forward + backward + Adam (lr 1e-3), batch {BATCH}")
        for w in windows:
            secs, t_steps, loss = bench_train(arrays, rows, mods, w, args.steps, seed=0)
            res[f"train_ms_b{BATCH}_w{w:.1f}"] = report(
                f"window {w:.2f} s ({t_steps} steps/stream)", secs, "ms")
            print(f"    (last loss {loss:.4f}, finite: {np.isfinite(loss)})")
    if "infer" in which:
        print("infer: batch-1 full forward, inference_mode")
        secs = bench_infer(arrays, rows, mods, args.window, args.infer_calls)
        res["infer_ms_b1"] = report(f"window {args.window:.2f} s", secs, "ms")
    if "stream" in which:
        print("stream: batch 1, inference_mode")
        all_secs, per, rel = bench_stream(mods, args.stream_updates, args.releases)
        res["stream_update_us"] = report(f"update: one LSTMCell step x {len(mods)} encoders",
                                         all_secs, "us")
        for m, s in per.items():
            res[f"stream_update_{m}_us"] = report(f"  {m} encoder only", s, "us")
        res["release_ms"] = report("release: fusion + 60 decoder steps", rel, "ms")
    res = {k: round(v, 4) if isinstance(v, float) else v for k, v in res.items()}
    print("JSON: " + json.dumps(res, sort_keys=True))


if __name__ == "__main__":
    main()
