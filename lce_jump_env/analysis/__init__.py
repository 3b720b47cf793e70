"""The analysis layer: what the runs of the simulator mean.

Everything here works on :class:`~lce_jump_env.simulate.Trajectory` objects, on plain arrays or
on batches of runs of the kernels, and needs no RL library. It imports the simulator
(:mod:`lce_jump_env.params`, :mod:`~lce_jump_env.physics`, :mod:`~lce_jump_env.simulate`,
:mod:`~lce_jump_env.series`, :mod:`~lce_jump_env.distributed`) and nothing above it.

* :mod:`.periods` -- Poincare sections, periods and regimes (:func:`classify`, :class:`Regime`);
* :mod:`.chaos` -- the conditional Lyapunov exponent and the 0-1 test;
* :mod:`.energy` -- the work of the Hertz force and of the damping;
* :mod:`.runs` -- many runs of the batch kernel reduced to :class:`~.runs.RunSummary`;
* :mod:`.sweeps` -- bifurcation diagrams, ensembles, basin and regime maps (cached by
  :mod:`.cache`);
* :mod:`.orbits` -- periodic orbits by Newton on the section map;
* :mod:`.transients` -- long runs until settled, escape rates;
* :mod:`.plots` -- every figure (matplotlib, imported when a figure is drawn).

``lce_jump_env.analysis`` itself re-exports the names of :mod:`.periods`, :mod:`.chaos` and
:mod:`.energy` (the former module ``analysis.py``); the other modules are imported by name.
"""

from .chaos import (LyapunovResult, _block_stderr, conditional_lyapunov,  # noqa: F401
                    conditional_lyapunov_batch, lyapunov_map, zero_one_test)
from .energy import (WorkBalance, _trapz, cycle_work, hertz_force,  # noqa: F401
                     lit_equilibrium_radius, orbit_window_work, window_work_series, work_balance,
                     work_from_samples)
from .periods import (MAX_PERIOD, PERIOD_TOL, REGIME_KINDS, Regime, apex_sequence, classify,
                      classify_trajectory, detect_period, detect_period_rows, poincare_section,
                      same_attractor)

from . import chaos as _chaos, energy as _energy, periods as _periods  # noqa: E402

__all__ = [*_periods.__all__, *_chaos.__all__, *_energy.__all__]
