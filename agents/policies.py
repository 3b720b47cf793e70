"""Print what a saved controller is; convert your own run folders' ``vecnormalize.pkl``.

    python -m agents.policies FOLDER... [--to-npz]

The loader and the policy protocol are :mod:`lce_jump_env.control.policies`
(``lce_jump_env.load_policy``).
"""

from __future__ import annotations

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

    for f in args.folders:
        d = Path(f)
        if args.to_npz:
            import pickle

            pkl = d / "vecnormalize.pkl"
            if not pkl.is_file():
                print(f"{d}: no vecnormalize.pkl")
                continue
            with open(pkl, "rb") as fh:
                v = pickle.load(fh)  # noqa: S301 - the user's own files, by this flag
            save_vecnormalize(v, d / "vecnormalize.npz")
            print(f"{d}: wrote vecnormalize.npz")
        p = _load_policy(d)
        print(f"{d}: {p!r}, needs_simulator={p.needs_simulator}; {p.description}")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
