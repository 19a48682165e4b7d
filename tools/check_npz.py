#!/usr/bin/env python3
"""Print each array's name, dtype and shape in .npz files, using numpy only.

Used by CI to prove that tossnet shards open with plain `numpy.load`.
Usage: check_npz.py FILE.npz [FILE.npz ...]   (exit status 1 on any failure)
"""
import sys

import numpy as np


def main(paths):
    if not paths:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    ok = True
    for path in paths:
        try:
            # allow_pickle=False: shards must hold plain numeric arrays only.
            with np.load(path, allow_pickle=False) as z:
                print(path)
                for name in z.files:
                    a = z[name]
                    print(f"  {name}\t{a.dtype}\t{a.shape}")
        except Exception as e:  # report every file, then fail
            print(f"{path}: error: {e}", file=sys.stderr)
            ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
