"""Deprecated: the former ``lce_jump_env.bench_env``, a shim over its new place (see
:data:`lce_jump_env._moved.MOVED`); it warns on import and re-exports the same objects."""

from ._moved import moved

globals().update(moved("lce_jump_env.bench_env"))


if __name__ == "__main__":  # python -m lce_jump_env.bench_env (now: python -m lce_jump_env.cli.bench_env)
    main()
