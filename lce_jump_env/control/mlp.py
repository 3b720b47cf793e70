"""A batch-invariant MLP forward pass: row ``k`` of the result does not depend on the other rows.

A torch batch forward pass rounds differently with the batch size, and the chaos amplifies a
difference of 1e-7 into another outcome; here each row sums its inputs in one fixed order, so a
policy or a value acts on one env exactly as on that env in a batch of any size
(:mod:`lce_jump_env.control.policies`, :class:`lce_jump_env.control.lookahead.FVIController`).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numba as nb
import numpy as np

__all__ = ["mlp_forward", "torch_layers", "ACT_NONE", "ACT_TANH", "ACT_RELU", "ACT_SILU",
           "ACT_NAMES"]

ACT_NONE, ACT_TANH, ACT_RELU, ACT_SILU = 0, 1, 2, 3
ACT_NAMES = {"tanh": ACT_TANH, "relu": ACT_RELU, "silu": ACT_SILU, "identity": ACT_NONE}


# ----------------------------------------------------------------------------------------------
# a batch-invariant MLP forward pass
# ----------------------------------------------------------------------------------------------
_BLOCK = 32


@nb.njit(cache=True, parallel=True)
def _dense_t(XT, W, b, act):  # pragma: no cover - numba
    # features x rows layout, rows in blocks: the innermost loop runs over the rows of a block
    # (vectorised across them), and every row sums its inputs in the same order i = 0, 1, ...,
    # so a row's result does not depend on the batch, its blocking or the threads
    n_in, n = XT.shape
    n_out = W.shape[0]
    out = np.empty((n_out, n))
    n_blk = (n + _BLOCK - 1) // _BLOCK
    for q in nb.prange(n_blk):
        k0 = q * _BLOCK
        k1 = min(n, k0 + _BLOCK)
        acc = np.empty(_BLOCK)
        for j in range(n_out):
            for k in range(k1 - k0):
                acc[k] = b[j]
            for i in range(n_in):
                w = W[j, i]
                for k in range(k1 - k0):
                    acc[k] += w * XT[i, k0 + k]
            for k in range(k1 - k0):
                s = acc[k]
                if act == ACT_TANH:
                    s = math.tanh(s)
                elif act == ACT_RELU:
                    s = max(s, 0.0)
                elif act == ACT_SILU:
                    s = s / (1.0 + math.exp(-s))
                out[j, k0 + k] = s
    return out


def mlp_forward(X: np.ndarray, layers: Sequence[tuple[np.ndarray, np.ndarray, int]]) -> np.ndarray:
    """``X`` (n, d) through ``layers`` of ``(W, b, activation)`` in float64, each row on its own
    with a fixed summation order: row ``k`` of the result does not depend on the other rows."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"mlp_forward: X must be 2-D (rows, features), got shape {X.shape}")
    h = np.ascontiguousarray(X.T)
    for W, b, act in layers:
        # the kernel has no bounds check: a bias shorter than the weight's rows would be read
        # past its end (garbage actions, or a crash)
        if W.ndim != 2 or b.shape != (W.shape[0],):
            raise ValueError(f"mlp_forward: a layer needs (out, in) weights and an (out,) bias, "
                             f"got {W.shape} and {b.shape}")
        if h.shape[0] != W.shape[1]:
            raise ValueError(f"mlp_forward: a layer takes {W.shape[1]} inputs, got {h.shape[0]}")
        h = _dense_t(h, W, b, act)
    return np.ascontiguousarray(h.T)


def torch_layers(modules: Any, state: Mapping[str, Any] | None = None, prefix: str = "",
                 activation: int | None = None, last_activation: int | None = None
                 ) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """The ``(W, b, activation)`` layers of a ``torch.nn.Sequential`` (or of the Linear layers
    ``prefix<i>.weight`` in a state dict of arrays or tensors, each followed by ``activation``,
    the last by ``last_activation`` where given), as float64 arrays. From a state dict no torch
    is needed (:func:`lce_jump_env.control.folder.load_weights` reads one without it)."""
    layers: list[list[Any]] = []
    if state is None:
        import torch

        for m in modules:
            if isinstance(m, torch.nn.Linear):
                layers.append([m.weight.detach().double().numpy().copy(),
                               m.bias.detach().double().numpy().copy(), ACT_NONE])
            else:
                name = type(m).__name__.lower()
                if name not in ACT_NAMES or not layers:
                    raise ValueError(f"torch_layers: unsupported module {type(m).__name__}")
                layers[-1][2] = ACT_NAMES[name]
        return [tuple(x) for x in layers]  # type: ignore[misc]
    idx = sorted({int(k[len(prefix):].split(".")[0]) for k in state
                  if k.startswith(prefix) and k.endswith(".weight")})
    for j, i in enumerate(idx):
        W = np.array(state[f"{prefix}{i}.weight"], dtype=np.float64)
        b = np.array(state[f"{prefix}{i}.bias"], dtype=np.float64)
        layers.append([W, b, activation if activation is not None else ACT_NONE])
    if layers and last_activation is not None:
        layers[-1][2] = last_activation
    return [tuple(x) for x in layers]  # type: ignore[misc]
