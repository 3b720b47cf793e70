"""The version of lce_jump_env (read by the build: ``pyproject.toml``)."""

__version__ = "0.2.0"
