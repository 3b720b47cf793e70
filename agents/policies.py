"""Print what a saved controller is; convert your own run folders' ``vecnormalize.pkl``.

    python -m agents.policies FOLDER... [--to-npz]

The loader and the policy protocol are :mod:`lce_jump_env.control.policies`
(``lce_jump_env.load_policy``).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Sequence

from lce_jump_env.control.policies import load_policy as _load_policy


def _main(argv: Sequence[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m agents.policies", description=(
        "Load a saved controller and print what it is; --to-npz converts the vecnormalize.pkl "
        "of YOUR OWN run folders to the data-only vecnormalize.npz (it unpickles them)."))
    ap.add_argument("folders", nargs="+")
    ap.add_argument("--to-npz", action="store_true")
    args = ap.parse_args(argv)
    from lce_jump_env.control.normalizer import save_vecnormalize

    rc = 0
    for f in args.folders:
        d = Path(f)
        if args.to_npz:
            import pickle

            # agents.train keeps it in the run folder, RL Zoo in <run>/<env_id>/
            pkls = [d / "vecnormalize.pkl", *sorted(d.glob("*/vecnormalize.pkl"))]
            pkl = next((p for p in pkls if p.is_file()), None)
            if pkl is None:
                print(f"{d}: no vecnormalize.pkl")
                continue
            with open(pkl, "rb") as fh:
                v = pickle.load(fh)  # noqa: S301 - the user's own files, by this flag
            save_vecnormalize(v, pkl.with_suffix(".npz"))
            print(f"{d}: wrote {pkl.with_suffix('.npz')}")
        try:
            p = _load_policy(d)
        except (OSError, ValueError) as e:  # ModelFolderError (a ValueError): one line
            print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
            rc = 2
            continue
        print(f"{d}: {p!r}, needs_simulator={p.needs_simulator}; {p.description}")
    return rc


if __name__ == "__main__":
    raise SystemExit(_main())
