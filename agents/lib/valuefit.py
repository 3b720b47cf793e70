"""The fit of fitted value iteration (:mod:`agents.fvi`): the value net on the targets of its
simulated beats, sweep after sweep, and the code it replaced (issue 28), kept as the reference
that ``tests/test_train_speed.py`` and ``python -m agents.train_cost`` compare it with.

A sweep evaluates the net on every successor ``x' = F(x, a)`` of the data (21 per state) and
then takes ``epochs`` passes of Adam over the states: at 256 hidden units the successors' forward
pass is about 60 % of a sweep and the minibatch steps the rest. :func:`fit_value` computes the
successors' features once per fit instead of once per sweep, evaluates only the simulated beats
and in cache-sized chunks (a row of a torch forward pass does not depend on the rows beside
it, checked bit for bit in the tests), and leaves the minibatch steps as they were: the weights
after a fit are :func:`reference_fit`'s to the last bit. The torch threads do not change them
either (the tests run both); on this package's 2-core machine shared with other jobs one thread
costs half the time of two (``python -m agents.train_cost``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lce_jump_env.control.lookahead import OrbitReward, predict_value

__all__ = ["fit_value", "reference_fit", "successor_features", "successor_values"]


#: rows of one forward pass of the value net over the successors (a row's value does not
#: depend on the rows beside it, so the chunk only sets the memory: 16384 rows keep the
#: activations in the cache, where the 200,000 of ``predict_value`` cost a third more time)
_CHUNK = 16_384


def successor_features(rew: OrbitReward, Xn: np.ndarray, ok: np.ndarray) -> Any:
    """The value net's features (a float32 tensor, one row per simulated beat, in the order of
    ``Xn[ok]``) of the successors ``Xn`` (n, C, 4) whose beats were simulated (``ok``): what
    every sweep of :func:`fit_value` evaluates, computed once (the successors do not change)."""
    import torch

    return torch.from_numpy(rew.features(Xn[ok]))


def successor_values(net: Any, Fn: Any, ok: np.ndarray) -> np.ndarray:
    """The torch net's float32 values (n, C) of the successors whose features
    :func:`successor_features` gave (0 where a beat failed: :func:`fit_value` never reads them).
    Row for row the values of :func:`~lce_jump_env.control.lookahead.predict_value` to the last
    bit (a torch row does not depend on the rows beside it: ``tests/test_train_speed.py``)."""
    import torch

    V = np.zeros(ok.shape, np.float32)
    with torch.inference_mode():
        V[ok] = np.concatenate([net(Fn[i:i + _CHUNK]).squeeze(-1).numpy()
                                for i in range(0, len(Fn), _CHUNK)]) if len(Fn) else 0.0
    return V


def fit_value(net: Any, rew: OrbitReward, X: np.ndarray, Xn: np.ndarray, ok: np.ndarray,
              cfg: Any, iters: int, gen: Any) -> float:
    """``iters`` sweeps of fitted value iteration: the targets
    ``clip(max_a [r(x') + gamma V(x')], 0, 1 / (1 - gamma))`` over the simulated beats (a
    failed one counts -1), then ``epochs`` passes of Adam over them in minibatches drawn from
    ``gen``; returns the last minibatch's loss. The successors' features are computed once and
    only the simulated beats are evaluated (the arithmetic of the code before issue 28, kept
    as :func:`reference_fit`, to the last bit)."""
    import torch

    R = rew(Xn)
    vmax = 1.0 / (1.0 - cfg.gamma)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    F = torch.from_numpy(rew.features(X))
    Fn = successor_features(rew, Xn, ok)
    loss = torch.tensor(0.0)
    for _ in range(iters):
        Q = np.where(ok, R + cfg.gamma * successor_values(net, Fn, ok), -1.0)
        y = torch.from_numpy(np.clip(Q.max(axis=1), 0.0, vmax).astype(np.float32))
        for _ in range(cfg.epochs):
            perm = torch.randperm(len(F), generator=gen)
            for b in range(0, len(F), cfg.batch_size):
                idx = perm[b:b + cfg.batch_size]
                loss = ((net(F[idx]).squeeze(-1) - y[idx]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
    return float(loss.item())


def reference_fit(net: Any, rew: OrbitReward, X: np.ndarray, Xn: np.ndarray, ok: np.ndarray,
                  cfg: Any, iters: int, gen: Any) -> float:
    """:func:`fit_value` as it was before issue 28 (``agents.fvi._fit``): the features and the
    values of every successor, failed beats included, in chunks of 200,000, every sweep."""
    import torch

    R = rew(Xn)
    vmax = 1.0 / (1.0 - cfg.gamma)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    F = torch.from_numpy(rew.features(X))
    loss = torch.tensor(0.0)
    for _ in range(iters):
        Q = np.where(ok, R + cfg.gamma * predict_value(net, rew, Xn), -1.0)
        y = torch.from_numpy(np.clip(Q.max(axis=1), 0.0, vmax).astype(np.float32))
        for _ in range(cfg.epochs):
            perm = torch.randperm(len(F), generator=gen)
            for b in range(0, len(F), cfg.batch_size):
                idx = perm[b:b + cfg.batch_size]
                loss = ((net(F[idx]).squeeze(-1) - y[idx]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
    return float(loss.item())
