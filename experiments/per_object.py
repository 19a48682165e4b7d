#!/usr/bin/env python3
"""Per-object means of `tossnet eval --json` errors (numpy only).

`tossnet eval --split S --json E.json` lists per-toss errors in the order of the split's toss
indices (splits.npz); this maps them back to each toss's object and prints, per object, the
mean position and orientation ADE and FDE.

Usage: python3 experiments/per_object.py DATA_DIR E.json [E2.json ...]
Several JSON files (e.g. the Analytical and ballistic baselines) give one column pair each.
"""
import json
import sys

import numpy as np


def objects_of(data, split):
    m = json.load(open(f"{data}/manifest.json"))
    names = [o["name"] for o in m["objects"]]
    if split == "all":
        idx = np.arange(m["n_tosses"])
    else:
        idx = np.load(f"{data}/splits.npz")[split]
    size = m["shard_size"]
    out = []
    cache = {}
    for i in idx:
        s = int(i) // size
        if s not in cache:
            cache[s] = np.load(f"{data}/shard_{s:05d}.npz")["object_id"]
        out.append(names[cache[s][int(i) % size]])
    return out


def main():
    data, files = sys.argv[1], sys.argv[2:]
    runs = [json.load(open(f)) for f in files]
    objs = objects_of(data, runs[0]["split"])
    for r in runs:
        if len(r["per_toss"]) != len(objs):
            sys.exit(f"{data}: {len(objs)} tosses in the split, {len(r['per_toss'])} in an eval file")
    head = "".join(f" | {r['predictor']} ADE m / rad | FDE m / rad" for r in runs)
    print(f"| object | tosses{head} |")
    print("|---|---" + "|---|---" * len(runs) + "|")
    for name in sorted(set(objs)) + ["all"]:
        sel = [k for k, o in enumerate(objs) if name in ("all", o)]
        cells = ""
        for r in runs:
            e = lambda key: np.mean([r["per_toss"][k][key] for k in sel])  # noqa: E731
            cells += (f" | {e('ade_pos_m'):.2e} / {e('ade_rotvec_rad'):.3f}"
                      f" | {e('fde_pos_m'):.2e} / {e('fde_rotvec_rad'):.3f}")
        print(f"| {name} | {len(sel)}{cells} |")


if __name__ == "__main__":
    main()
