"""The round loop of the round-based trainers (:mod:`agents.fvi`, :mod:`agents.fqi`,
:mod:`agents.tabulate`, :mod:`agents.distill`): what they share around the work of one round.

    runner = Rounds(meta, mpath, cfg.rounds, desc="fvi rounds", score="eval_success",
                    best_name="best_eval_success", progress=progress)
    meta = runner.run(one_round)       # one_round(rnd) -> (record, postfix)

A round's record (its fields after ``"round"``) is appended to ``meta["rounds"]`` with its
``wall_seconds``, and ``meta.json`` is replaced whole (strict JSON) after every round, so an interrupted run resumes
after its last finished round (:func:`agents.lib.settings.open_run`). Ctrl-C, or a SIGTERM (what
``kill``, ``timeout`` and job schedulers send), ends the run as ``"interrupted"`` with every
finished round kept and the status and best score written. ``meta["wall_seconds_total"]`` counts every
invocation, and ``meta[best_name]`` is the best score (None before the first round).

With ``section`` the rounds live in ``meta[section]["rounds"]`` and that record's
``wall_seconds`` is kept equal to ``meta["wall_seconds_total"]`` (the layout of
:mod:`agents.distill`, whose ``meta.json`` is also an SB3 run's).
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .provenance import write_json

__all__ = ["Rounds"]


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


@contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """Within: a SIGTERM raises ``KeyboardInterrupt`` as Ctrl-C does (in the main thread only,
    where Python delivers signals; the handler before is restored after)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)


class Rounds:
    """The rounds ``len(meta["rounds"])`` .. ``total - 1`` of a run whose ``meta.json`` is
    ``mpath``; ``score`` names the field of a round's record that :meth:`improves` ranks."""

    def __init__(self, meta: dict[str, Any], mpath: Path, total: int, *, desc: str, score: str,
                 best_name: str, progress: bool = True, section: str | None = None):
        self.meta, self.mpath, self.total = meta, Path(mpath), int(total)
        self.desc, self.score, self.best_name, self.progress = desc, score, best_name, progress
        self.section = section
        self.rounds: list[dict[str, Any]] = (meta if section is None else meta[section])["rounds"]
        self.best = max((r[score] for r in self.rounds), default=None)
        wall = meta.get("wall_seconds_total") if section is None else meta[section]["wall_seconds"]
        self._t0, self._wall0 = time.time(), float(wall or 0.0)

    @property
    def done(self) -> int:
        """The rounds already in the run."""
        return len(self.rounds)

    def improves(self, score: float) -> bool:
        """Whether ``score`` is at least the best so far (a later round wins a tie); it then
        becomes the best."""
        if self.best is None or score >= self.best:
            self.best = score
            return True
        return False

    def _write(self) -> None:
        self.meta["wall_seconds_total"] = round(self._wall0 + time.time() - self._t0, 1)
        if self.section is not None:
            self.meta[self.section]["wall_seconds"] = self.meta["wall_seconds_total"]
        write_json(self.mpath, self.meta)

    def run(self, one_round: Callable[[int], tuple[dict[str, Any], dict[str, Any]]]
            ) -> dict[str, Any]:
        """Run the rounds left (``one_round(rnd)`` returns the round's record and the progress
        bar's postfix); returns ``meta`` with its status."""
        from tqdm import tqdm

        bar = tqdm(total=self.total, initial=min(self.done, self.total), desc=self.desc,
                   disable=not self.progress)
        status = "finished"
        try:
            with _sigterm_interrupts():
                for rnd in range(self.done, self.total):
                    t1 = time.time()
                    record, postfix = one_round(rnd)
                    self.rounds.append({"round": rnd, **record,
                                        "wall_seconds": round(time.time() - t1, 1)})
                    self._write()
                    bar.update()
                    bar.set_postfix(**postfix)
        except KeyboardInterrupt:
            status = "interrupted"
        finally:
            bar.close()
        self.meta["status"] = status
        self.meta[self.best_name] = self.best
        self._write()
        return self.meta
