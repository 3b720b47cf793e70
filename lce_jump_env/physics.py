"""Every numba kernel of the package: the right-hand side, the paper's RK4 and the event integrator.

The model (dimensionless, Eqs. 15-19 of Sun et al. 2023), state ``(y, ydot, r, rdot, phi)``::

    y''  = -g - beta y' + (4/3) E sqrt(r) (r - y)^(3/2)      while y <= r (Hertz contact)
    y''  = -g - beta y'                                        while y > r  (flight)
    r''  = n1/(rho_L V_L r) - P_ext r^2/(rho_L V_L)
           - 2 (r - 1 - eps_L)/(r rho_L (1 + eps_L)) - alpha r^2/(rho_L V_L) r',  eps_L = -C0 phi
    phi' = I (1 - phi) - phi     while r > R_p (coating open, lit)
    phi' = -phi                  while r <= R_p (dark)

The radius and cis fraction do not depend on the height: ``(r, r', phi)`` is an autonomous
self-oscillator (the "beating"), and the height is a ball bouncing on the beating balloon.

Kernels are pure: flat float arrays in, arrays and a status code out; no Python objects, no
randomness, no exceptions. Parameters arrive as ``p``, a float64 array in the order of
:data:`lce_jump_env.params.PARAM_NAMES`. All kernels live in this one module because numba's
``cache=True`` does not notice edits to a cached kernel imported from another module.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import inspect
import math
import os
import sys
from collections import namedtuple

import numba as nb
import numpy as np
from llvmlite import binding as _llvm
from llvmlite import ir as _ir
from numba import prange, types
from numba.core import cgutils, errors, event, sigutils
from numba.core.registry import CPUDispatcher
from numba.extending import intrinsic

# Threading layer of the parallel kernels. numba's default pick here (OpenMP, GNU libgomp) makes
# a prange batch on a 2-core machine slower than one core (its spin-waiting workers compete with
# the threads doing the work); numba's own "workqueue" layer scales. Chosen unless the user set
# NUMBA_THREADING_LAYER; it only takes effect before the first parallel kernel runs.
if "NUMBA_THREADING_LAYER" not in os.environ and nb.config.THREADING_LAYER == "default":
    nb.config.THREADING_LAYER = "workqueue"


#: How long the first compile of the env's kernels takes, as the compile message says (measured
#: with ``python -m lce_jump_env.cli.cold_start`` on a 2-core machine; see docs/env.md).
COMPILE_TIME = "20-35 s of CPU time on 2 cores"
_MESSAGE = ("lce_jump_env: compiling the simulator's numba kernels into numba's cache, once "
            f"({COMPILE_TIME}; later runs load them; 'lce-jump warmup' compiles them ahead)")
_WAIT_MESSAGE = ("lce_jump_env: waiting for another process that is compiling the simulator's "
                 "numba kernels into the cache")
_announced = False  # the compile message was printed by this process
_compiling = 0  # depth of the kernel compiles running in this process


class _CompileMessage(event.Listener):
    """Prints :data:`_MESSAGE` once per process, when numba starts compiling one of the kernels of
    this module (numba's "numba:compile" event: a load from the cache does not raise it)."""

    def on_start(self, ev: event.Event) -> None:
        global _announced
        if not _announced and isinstance(ev.data.get("dispatcher"), _Kernel):
            _announced = True
            print(_MESSAGE, file=sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        pass


event.register("numba:compile", _CompileMessage())


@contextlib.contextmanager
def _cache_lock(kernel: "_Kernel"):
    """Hold an exclusive lock on a file in ``kernel``'s cache directory (POSIX ``flock``).

    Processes that start together (the workers of an async vector env or of SB3's
    ``SubprocVecEnv``) would otherwise each compile the same kernels: the first one compiles,
    the others wait and then load its result from the cache. Without ``fcntl`` or a writable
    cache directory, no lock.
    """
    try:
        import fcntl

        path = kernel._cache._cache_path
        os.makedirs(path, exist_ok=True)
        f = open(os.path.join(path, "lce_jump_env.compile.lock"), "a")
    except (ImportError, AttributeError, OSError):
        yield
        return
    with f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            print(_WAIT_MESSAGE, file=sys.stderr, flush=True)
            fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


class _Kernel(CPUDispatcher):
    """numba's dispatcher with two changes.

    - A call from another kernel is compiled for the plain types of its arguments (``int64``,
      ``bool``), never for their literal values. numba types a constant argument
      (``_advance(..., R_MAX, True, ...)``, ``n_ev = 0``) as a literal, and compiled the callee,
      with everything it links in, once per literal value and once more for each intermediate
      type its type inference met on the way: the env's step kernel compiled ``_advance`` six
      times. Arithmetic is the same for a literal and a plain argument, so the results are too.
    - A compile started from Python holds the lock of :func:`_cache_lock`, so that concurrent
      processes compile a kernel once between them (numba looks in its cache again first).
    """

    def get_call_template(self, args, kws):
        return super().get_call_template(tuple(types.unliteral(a) for a in args),
                                         {k: types.unliteral(v) for k, v in kws.items()})

    def compile(self, sig):
        # the units first, each compiled (or loaded) on its own: not nested in this compile
        for unit in self._units():
            unit.load()
        return self._compile(sig)

    def _compile(self, sig):
        global _compiling
        if _compiling or not self._can_compile:
            return super().compile(sig)
        args, _ = sigutils.normalize_signature(sig)
        if tuple(args) in self.overloads:
            return super().compile(sig)
        _compiling += 1
        # numba's compile makes cyclic garbage by the million: the collector's passes over the
        # live compiler state cost about a tenth of a cold compile. Off until it is done.
        collect = gc.isenabled()
        gc.disable()
        try:
            with _cache_lock(self):
                return super().compile(sig)
        finally:
            _compiling -= 1
            if collect:
                gc.enable()

    def _units(self) -> tuple[_Unit, ...]:
        """The separately compiled kernels (:class:`_Unit`) that this kernel's code calls, itself
        or through the kernels it calls (found from the names its Python function reads)."""
        units = self.__dict__.get("_lce_units")
        if units is None:
            self._lce_units = ()  # a cycle ends here
            found: dict[int, _Unit] = {}
            glb = self.py_func.__globals__
            for name in self.py_func.__code__.co_names:
                obj = glb.get(name)
                unit = _UNITS.get(id(obj))
                if unit is not None:
                    found[id(unit)] = unit
                elif isinstance(obj, _Kernel) and obj is not self:
                    for u in obj._units():
                        found[id(u)] = u
            units = self._lce_units = tuple(found.values())
        return units


#: the separately compiled kernels, by the id of the intrinsic that calls each
_UNITS: dict[int, _Unit] = {}


class _Unit:
    """A kernel compiled once, on its own, and called from other kernels through its address.

    numba compiles a kernel that another kernel calls into the caller's code as well: the
    caller's LLVM module links in the callee's, optimises the whole again and generates its
    machine code again, and so on up every level of calls. The event integrator (the DOP853
    steps, the boundary layers, the event search) sits four levels below the env's step kernel,
    so it was optimised and compiled five times on a cold cache. A unit is compiled for the one
    signature ``argtypes`` (arrays of layout ``A`` take any layout) and its callers call it
    through a pointer held in a C global (``ctypes``, registered with LLVM by name at import):
    their code holds the call, not the unit's code. :meth:`load` compiles the unit (or loads it
    from numba's cache) and sets the pointer; a kernel loads the units its code reaches each
    time numba compiles or loads it (``_Kernel.compile``), before it can run.

    The arithmetic is the same instructions (no fast-math either way), so the results are the
    same bits; only the inlining across the call is gone.
    """

    def __init__(self, kernel: _Kernel, argtypes: tuple):
        self.kernel = kernel
        self.argtypes = tuple(argtypes)
        self.name = kernel.py_func.__name__ if not nb.config.DISABLE_JIT else kernel.__name__
        self.symbol = f"lce_jump_env.physics.{self.name}.address"
        self._slot = ctypes.c_void_p(0)
        self.restype = None
        if nb.config.DISABLE_JIT:
            self.call = kernel
            return
        _llvm.add_symbol(self.symbol, ctypes.addressof(self._slot))
        self.call = self._intrinsic()
        _UNITS[id(self.call)] = self

    def load(self) -> None:
        """Compile (or load from the cache) the kernel and set the pointer its callers read."""
        if self._slot.value:
            return
        self.kernel.compile(self.argtypes)
        cres = self.kernel.overloads[self.argtypes]
        self.restype = cres.signature.return_type
        self._slot.value = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)

    def _intrinsic(self):
        unit = self

        def typer(typingctx, *args):
            args = tuple(types.unliteral(a) for a in args)
            if len(args) != len(unit.argtypes):
                raise errors.TypingError(f"{unit.name} takes {len(unit.argtypes)} arguments, "
                                         f"got {len(args)}")
            for i, (a, t) in enumerate(zip(args, unit.argtypes)):
                if a != t and typingctx.can_convert(a, t) is None:
                    raise errors.TypingError(f"{unit.name}: argument {i} is {a}, not {t}")
            unit.load()
            sig = unit.restype(*args)

            def codegen(context, builder, signature, llargs):
                fnty = context.call_conv.get_function_type(unit.restype, unit.argtypes)
                mod = builder.module
                gv = mod.globals.get(unit.symbol)
                if gv is None:
                    gv = _ir.GlobalVariable(mod, _ir.IntType(8).as_pointer(), name=unit.symbol)
                    gv.linkage = "external"
                fn = builder.bitcast(builder.load(gv), fnty.as_pointer())
                cargs = [context.cast(builder, v, a, t)
                         for v, a, t in zip(llargs, signature.args, unit.argtypes)]
                status, res = context.call_conv.call_function(builder, fn, unit.restype,
                                                              unit.argtypes, cargs)
                with cgutils.if_unlikely(builder, status.is_error):
                    context.call_conv.return_status_propagate(builder, status)
                return res

            return sig, codegen

        # numba reads the intrinsic's arguments from the typer's signature (a ``*args`` one
        # would be lowered as a star-argument call): name them
        param = inspect.Parameter
        typer.__signature__ = inspect.Signature(
            [param("typingctx", param.POSITIONAL_ONLY)]
            + [param(f"a{i}", param.POSITIONAL_OR_KEYWORD) for i in range(len(self.argtypes))])
        typer.__name__ = f"_call_{self.name}"
        return intrinsic(typer)


def _decorator(**options):
    """A kernel decorator with numba's target ``options``."""
    opts = dict(nopython=True, error_model="numpy", **options)

    def wrap(func):
        if nb.config.DISABLE_JIT:
            return func
        kernel = _Kernel(py_func=func, locals={}, targetoptions=opts)
        kernel.enable_caching()
        return kernel

    return wrap


# One decorator for every kernel (pjit: with prange loops over the cores; nogil_jit: releasing
# the GIL). Compiled code is cached (numba's cache=True): reused across processes.
# No fastmath: chaotic trajectories amplify re-associated floating point into different orbits,
# and bit-for-bit determinism (same seed, same episode) is part of the env contract.
# error_model="numpy": division by zero gives inf/nan (caught by the finiteness checks) instead of
# raising inside a kernel.
jit = _decorator()
pjit = _decorator(parallel=True)
nogil_jit = _decorator(nogil=True)

# Parameter indices (the order of PARAM_NAMES).
C0_, V_L_, P_EXT_, BETA_, N1_, RHO_L_, ALPHA_, E_, G_, R_P_, I_ = range(11)

# Status codes returned by the integrators.
DONE = 0  # reached t_end
OUT_FULL = 1  # the output buffer is full; call again to continue
EV_FULL = 2  # the event buffer is full; call again to continue
MAX_STEPS = 3  # the step budget is spent
NONFINITE = 4  # the state became NaN or infinite
STEP_UNDERFLOW = 5  # the adaptive step fell below its floor
NONPHYSICAL = 6  # the radius became <= 0
STATUS_NAMES = ("done", "output buffer full", "event buffer full", "max_steps reached",
                "non-finite state", "step size underflow", "radius <= 0")

# Event kinds, the first column of the event buffer (columns: kind, t, y, ydot, r, rdot, phi).
APEX = 0  # maximum of y in flight (ydot crosses 0 downwards)
CONTACT_ON = 1  # y falls to r: contact with the substrate begins
CONTACT_OFF = 2  # y rises above r: take-off
LIGHT_ON = 3  # r rises above R_p: the coating opens
LIGHT_OFF = 4  # r falls to R_p: the coating shuts
R_MAX = 5  # maximum of r (rdot crosses 0 downwards): one per beating cycle
EVENT_NAMES = ("apex", "contact_on", "contact_off", "light_on", "light_off", "r_max")
N_EV_COLS = 7
N_OUT_COLS = 7  # t, y, ydot, r, rdot, phi, lit

# A maximum of r counts only if rdot was above this at the step's start: at rest (the beating
# died) rounding noise in rdot would otherwise cross zero over and over.
_RDOT_EPS = 1e-8

# Room an integrator step may need in the event buffer (record events + one mode event).
_EV_ROOM = 4


# --------------------------------------------------------------------------------------------
# The right-hand side
# --------------------------------------------------------------------------------------------
@jit
def hertz_force(y, r, E):
    """Hertz contact force (Eq. 1, per unit mass): (4/3) E sqrt(r) d^(3/2), d = r - y >= 0."""
    d = r - y
    if d <= 0.0:
        return 0.0
    return (4.0 / 3.0) * E * math.sqrt(r) * d * math.sqrt(d)


@jit
def radial_accel(r, rdot, phi, p):
    """r'' of Eq. 16: gas pressure, external pressure, membrane tension and radial damping."""
    C0 = p[C0_]
    V_L = p[V_L_]
    P_ext = p[P_EXT_]
    n1 = p[N1_]
    rho_L = p[RHO_L_]
    alpha = p[ALPHA_]
    eps_L = -C0 * phi
    rV = rho_L * V_L
    return (n1 / (rV * r) - P_ext * r * r / rV
            - 2.0 * (r - 1.0 - eps_L) / (r * rho_L * (1.0 + eps_L))
            - alpha * r * r / rV * rdot)


@jit
def accel(y, ydot, r, rdot, phi, p):
    """Accelerations ``(y'', r'')`` of Eqs. 15 and 16 at the given state."""
    yddot = -p[G_] - p[BETA_] * ydot + hertz_force(y, r, p[E_])
    return yddot, radial_accel(r, rdot, phi, p)


@jit
def phi_rate(phi, lit, I):
    """phi' of Eq. 10 in dimensionless form: I(1 - phi) - phi when lit, -phi in the dark."""
    if lit:
        return I * (1.0 - phi) - phi
    return -phi


@jit
def phi_exact(tau, phi_a, lit, I):
    """Closed form of phi a time ``tau`` after it was ``phi_a`` on one light piece (Eqs. 17-19)."""
    if lit:
        phi_inf = I / (I + 1.0)
        return phi_inf + (phi_a - phi_inf) * math.exp(-(I + 1.0) * tau)
    return phi_a * math.exp(-tau)


@jit
def rhs5(t, s, p, lit, out):
    """Full five-component right-hand side with the light state ``lit`` held fixed."""
    y = s[0]
    ydot = s[1]
    r = s[2]
    rdot = s[3]
    phi = s[4]
    yddot, rddot = accel(y, ydot, r, rdot, phi, p)
    out[0] = ydot
    out[1] = yddot
    out[2] = rdot
    out[3] = rddot
    out[4] = phi_rate(phi, lit, p[I_])


@jit
def free_flight(tau, y, ydot, g, beta):
    """Exact free flight ``y'' = -g - beta y'`` over a time ``tau``: returns ``(y, ydot)``."""
    if beta * tau < 1e-8:
        return y + ydot * tau - 0.5 * g * tau * tau, ydot - g * tau
    e = math.exp(-beta * tau)
    vinf = g / beta
    return y + (ydot + vinf) * (1.0 - e) / beta - vinf * tau, (ydot + vinf) * e - vinf


@jit
def flight_apex(y, ydot, g, beta):
    """Exact time-to-apex and apex height of a free flight from ``(y, ydot)`` with ``ydot > 0``.

    From ``ydot(tau) = 0``: ``tau = log(1 + x)/beta`` with ``x = beta ydot/g``, and
    ``y_apex = y + g (x - log(1 + x))/beta^2`` (series for small ``x`` avoids cancellation).
    """
    x = beta * ydot / g
    if x < 1e-4:
        # x - log1p(x) = x^2/2 - x^3/3 + x^4/4 - ...;  log1p(x)/x = 1 - x/2 + x^2/3 - ...
        tau = ydot / g * (1.0 - x / 2.0 + x * x / 3.0 - x * x * x / 4.0)
        h = ydot * ydot / g * (0.5 - x / 3.0 + x * x / 4.0 - x * x * x / 5.0)
        return tau, y + h
    return math.log1p(x) / beta, y + g * (x - math.log1p(x)) / (beta * beta)


# --------------------------------------------------------------------------------------------
# The paper's method: classic RK4 at a fixed step
# --------------------------------------------------------------------------------------------
@jit
def _rk4_scalar(y, ydot, r, rdot, phi, h, p, lit):
    """One classic RK4 step (Eqs. 20-21) on all five components, light state held fixed."""
    I = p[I_]
    a1, b1 = accel(y, ydot, r, rdot, phi, p)
    f1 = phi_rate(phi, lit, I)
    y2 = y + 0.5 * h * ydot
    v2 = ydot + 0.5 * h * a1
    r2 = r + 0.5 * h * rdot
    w2 = rdot + 0.5 * h * b1
    q2 = phi + 0.5 * h * f1
    a2, b2 = accel(y2, v2, r2, w2, q2, p)
    f2 = phi_rate(q2, lit, I)
    y3 = y + 0.5 * h * v2
    v3 = ydot + 0.5 * h * a2
    r3 = r + 0.5 * h * w2
    w3 = rdot + 0.5 * h * b2
    q3 = phi + 0.5 * h * f2
    a3, b3 = accel(y3, v3, r3, w3, q3, p)
    f3 = phi_rate(q3, lit, I)
    y4 = y + h * v3
    v4 = ydot + h * a3
    r4 = r + h * w3
    w4 = rdot + h * b3
    q4 = phi + h * f3
    a4, b4 = accel(y4, v4, r4, w4, q4, p)
    f4 = phi_rate(q4, lit, I)
    c = h / 6.0
    return (y + c * (ydot + 2.0 * v2 + 2.0 * v3 + v4),
            ydot + c * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            r + c * (rdot + 2.0 * w2 + 2.0 * w3 + w4),
            rdot + c * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            phi + c * (f1 + 2.0 * f2 + 2.0 * f3 + f4))


@jit
def _rk4_step(s, h, p, lit, out):
    out[0], out[1], out[2], out[3], out[4] = _rk4_scalar(s[0], s[1], s[2], s[3], s[4], h, p, lit)


@jit
def _put_event(ev, n_ev, kind, t, y, ydot, r, rdot, phi):
    ev[n_ev, 0] = kind
    ev[n_ev, 1] = t
    ev[n_ev, 2] = y
    ev[n_ev, 3] = ydot
    ev[n_ev, 4] = r
    ev[n_ev, 5] = rdot
    ev[n_ev, 6] = phi
    return n_ev + 1


@jit
def _put_lerp_event(ev, n_ev, kind, t, h, theta, s0, s1):
    return _put_event(ev, n_ev, kind, t + theta * h,
                      s0[0] + theta * (s1[0] - s0[0]), s0[1] + theta * (s1[1] - s0[1]),
                      s0[2] + theta * (s1[2] - s0[2]), s0[3] + theta * (s1[3] - s0[3]),
                      s0[4] + theta * (s1[4] - s0[4]))


@jit
def rk4_integrate(s, t0, n_steps, h, p, locate_switch, stride, out, ev, record_from):
    """Fixed-step RK4 (Eqs. 20-21) on all five components, as in the paper.

    The light state is decided from ``r`` at the start of each step and held over the step (the
    paper's method, first order at each crossing of ``R_p``). With ``locate_switch`` the step that
    crosses ``R_p`` is split at the crossing, found by secant iteration on the step length, and the
    rest of the step is taken with the new light state; the time grid is kept.

    Parameters
    ----------
    s : float64[5], the state, advanced in place.
    t0 : start time. n_steps : number of steps of size h.
    stride : store every ``stride``-th step in ``out`` (rows t, y, ydot, r, rdot, phi, lit);
        ``stride <= 0`` stores nothing.
    ev : event buffer (rows kind, t, y, ydot, r, rdot, phi); events are located by interpolation
        between steps (apex by cubic Hermite, others linearly).
    record_from : events and output before this time are not stored.

    Returns
    -------
    (status, steps_done, n_out, n_ev)
    """
    s1 = np.empty(5)
    sm = np.empty(5)
    R_p = p[R_P_]
    n_out = 0
    n_ev = 0
    n_out_max = out.shape[0]
    n_ev_max = ev.shape[0]
    for k in range(n_steps):
        t = t0 + k * h
        store = stride > 0 and (k + 1) % stride == 0 and t + h >= record_from
        if store and n_out >= n_out_max:
            return OUT_FULL, k, n_out, n_ev
        lit = s[2] > R_p
        _rk4_step(s, h, p, lit, s1)
        crossed = (s1[2] > R_p) != lit
        if locate_switch and crossed:
            # secant on theta in (0, 1): r(t + theta h) = R_p under the old light state
            a = 0.0
            fa = s[2] - R_p
            b = 1.0
            fb = s1[2] - R_p
            theta = 0.5
            for _ in range(60):
                theta = b - fb * (b - a) / (fb - fa)
                if not (0.0 < theta < 1.0):
                    theta = 0.5 * (a + b)
                _rk4_step(s, theta * h, p, lit, sm)
                fm = sm[2] - R_p
                if abs(fm) < 1e-15 or abs(b - a) < 1e-15:
                    break
                if (fm > 0.0) == (fa > 0.0):
                    a, fa = theta, fm
                else:
                    b, fb = theta, fm
            _rk4_step(sm, (1.0 - theta) * h, p, not lit, s1)
        if not (math.isfinite(s1[0]) and math.isfinite(s1[1]) and math.isfinite(s1[2])
                and math.isfinite(s1[3]) and math.isfinite(s1[4])):
            return NONFINITE, k, n_out, n_ev
        if s1[2] <= 0.0:
            return NONPHYSICAL, k, n_out, n_ev
        t1 = t + h
        if t1 >= record_from:
            if n_ev + _EV_ROOM > n_ev_max:
                return EV_FULL, k, n_out, n_ev
            g0 = s[0] - s[2]
            g1 = s1[0] - s1[2]
            if g0 > 0.0 and g1 > 0.0 and s[1] > 0.0 and s1[1] <= 0.0:
                # apex: cubic Hermite of y on the step; ydot linear gives its time
                theta = s[1] / (s[1] - s1[1])
                th2 = theta * theta
                th3 = th2 * theta
                yh = ((2 * th3 - 3 * th2 + 1) * s[0] + (th3 - 2 * th2 + theta) * h * s[1]
                      + (-2 * th3 + 3 * th2) * s1[0] + (th3 - th2) * h * s1[1])
                n_ev = _put_event(ev, n_ev, APEX, t + theta * h, yh, 0.0,
                                  s[2] + theta * (s1[2] - s[2]), s[3] + theta * (s1[3] - s[3]),
                                  s[4] + theta * (s1[4] - s[4]))
            if s[3] > _RDOT_EPS and s1[3] <= 0.0:
                n_ev = _put_lerp_event(ev, n_ev, R_MAX, t, h, s[3] / (s[3] - s1[3]), s, s1)
            if (g0 > 0.0) != (g1 > 0.0):
                kind = CONTACT_ON if g0 > 0.0 else CONTACT_OFF
                n_ev = _put_lerp_event(ev, n_ev, kind, t, h, g0 / (g0 - g1), s, s1)
            if crossed:
                f0 = s[2] - R_p
                f1 = s1[2] - R_p
                kind = LIGHT_ON if f1 > 0.0 else LIGHT_OFF
                n_ev = _put_lerp_event(ev, n_ev, kind, t, h, f0 / (f0 - f1), s, s1)
        for i in range(5):
            s[i] = s1[i]
        if store:
            out[n_out, 0] = t1
            for i in range(5):
                out[n_out, i + 1] = s[i]
            out[n_out, 6] = 1.0 if s[2] > R_p else 0.0
            n_out += 1
    return DONE, n_steps, n_out, n_ev


@jit
def rk4_bare(s, t0, n_steps, h, p):
    """Hand-tight scalar RK4 with no events and no output: the speed baseline of ``lce-jump bench``.

    The same step and light rule as :func:`rk4_integrate`, on scalars held in registers.
    """
    y, ydot, r, rdot, phi = s[0], s[1], s[2], s[3], s[4]
    R_p = p[R_P_]
    for _ in range(n_steps):
        y, ydot, r, rdot, phi = _rk4_scalar(y, ydot, r, rdot, phi, h, p, r > R_p)
    s[0], s[1], s[2], s[3], s[4] = y, ydot, r, rdot, phi


# --------------------------------------------------------------------------------------------
# The event integrator: DOP853 on (y, ydot, r, rdot) with phi in closed form, stopping exactly at
# every light switch and contact change
# --------------------------------------------------------------------------------------------
# Dormand & Prince DOP853 (Hairer, Norsett & Wanner, Solving ODEs I, 2nd ed.), coefficients as
# in scipy.integrate (BSD-3-Clause). Stages 0-11 step, 12 = f(t + h, z_new), 13-15 dense output.
_DC = np.array([0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0, 1.0, 0.1, 0.2, 0.7777777777777778])
_DA = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.05260015195876773, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0197250569845379, 0.0591751709536137, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.02958758547680685, 0.0, 0.08876275643042054, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402, 0.008273789163814023, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671, 20.154067550477894, -43.48988418106996, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259, 0.0, 0.0, 0.0, 0.0],
    [0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483, -0.2462390374708025, -0.12419142326381637, 0.15329179827876568, 0.00820105229563469, 0.007567897660545699, -0.008298, 0.0, 0.0, 0.0],
    [0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566, -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584, -0.00034046500868740456, 0.1413124436746325, 0.0, 0.0],
    [-0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599, 4.06898981839711, 0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145, 2.9475147891527724, -9.15095847217987, 0.0],
])
_DB = np.array([0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259])
_DE3 = np.array([-0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034, 0.02265179219836082, 0.0])
_DE5 = np.array([0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502, 1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571, -0.022355307863886294, 0.0])
_DD = np.array([
    [-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917, 2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883, 0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356, -4.436036387594894],
    [10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028, -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398, -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448, 35.81684148639408],
    [19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758, 527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838, 0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716, 11.99229113618279],
    [-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455, 357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623, 29.8402934266605, -43.53345659001114, 96.32455395918828, -39.17726167561544, -149.72683625798564],
])

STOPPED = 7  # stopped at the requested event kind (stop_kind)
STATUS_NAMES = STATUS_NAMES + ("stopped at event",)
ALL_EVENTS = (1 << len(EVENT_NAMES)) - 1  # record_mask recording every kind

# The step memory of event_integrate_resumable, one float64 row per run (see fresh_memory).
(MEM_H_FLIGHT, MEM_H_ONSET, MEM_ONSET_PENDING, MEM_AIMED, MEM_D_MAX, MEM_T_A, MEM_PHI_A,
 MEM_T_FRESH, MEM_VALID) = range(9)
N_MEM = 9


def fresh_memory(n: int | None = None) -> np.ndarray:
    """An unset step memory for :func:`event_integrate_resumable` (``n`` rows for a batch)."""
    return np.zeros(N_MEM) if n is None else np.zeros((n, N_MEM))


@jit
def _f4(x, z, p, t_a, phi_a, lit, contact, sig, t_base, K, m):
    """Right-hand side on one piece, into row ``m`` of ``K``.

    Time mode (``sig`` False): ``x`` is the time and ``z = (y, ydot, r, rdot)``. phi comes from
    its closed form on the current light piece. In flight the Hertz force is left out even where
    a trial stage reaches ``y < r``: each mode keeps its own smooth vector field, extended past
    the boundary, so steps that cross it stay accurate and the crossing is located on their dense
    output instead of being rejected over and over.

    Contact-boundary mode (``sig`` True): the independent variable is ``x = sigma =
    sqrt(r - y)`` and ``z = (y, ydot, r, rdot, tau)`` with ``t = t_base + tau``. The Hertz force
    is ``(4/3) E sqrt(r) sigma^3``, smooth in sigma, while in time it has a singular second
    derivative at ``d = 0``; every derivative is multiplied by ``dt/dsigma = 2 sigma/d'``.
    """
    if sig:
        t = t_base + z[4]
    else:
        t = x
    phi = phi_exact(t - t_a, phi_a, lit, p[I_])
    yddot = -p[G_] - p[BETA_] * z[1]
    if sig:
        yddot += (4.0 / 3.0) * p[E_] * math.sqrt(z[2]) * x * x * x
    elif contact:
        yddot += hertz_force(z[0], z[2], p[E_])
    rddot = radial_accel(z[2], z[3], phi, p)
    if sig:
        ft = 2.0 * x / (z[3] - z[1])
        K[m, 0] = z[1] * ft
        K[m, 1] = yddot * ft
        K[m, 2] = z[3] * ft
        K[m, 3] = rddot * ft
        K[m, 4] = ft
    else:
        K[m, 0] = z[1]
        K[m, 1] = yddot
        K[m, 2] = z[3]
        K[m, 3] = rddot


@jit
def _dop853_step(t, z, h, p, t_a, phi_a, lit, contact, sig, t_base, n, K, tmp, znew, rtol,
                 atol):
    """One DOP853 step from (t, z) with ``K[0] = f(t, z)``: fills K[1..12] and znew[:n].

    Returns the scaled error norm of Hairer's combined 5th/3rd-order estimate (<= 1: accept).
    """
    for s in range(1, 12):
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += _DA[s, j] * K[j, i]
            tmp[i] = z[i] + h * acc
        _f4(t + _DC[s] * h, tmp, p, t_a, phi_a, lit, contact, sig, t_base, K, s)
    for i in range(n):
        acc = 0.0
        for j in range(12):
            acc += _DB[j] * K[j, i]
        znew[i] = z[i] + h * acc
    _f4(t + h, znew, p, t_a, phi_a, lit, contact, sig, t_base, K, 12)
    e5 = 0.0
    e3 = 0.0
    for i in range(n):
        sc = atol + rtol * max(abs(z[i]), abs(znew[i]))
        a5 = 0.0
        a3 = 0.0
        for j in range(13):
            a5 += _DE5[j] * K[j, i]
            a3 += _DE3[j] * K[j, i]
        a5 /= sc
        a3 /= sc
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)


@jit
def _dop853_dense(t, z, h, znew, p, t_a, phi_a, lit, contact, sig, t_base, n, K, tmp, F):
    """Seventh-order dense output of the step just taken (three extra stages): fills F."""
    for s in range(13, 16):
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += _DA[s, j] * K[j, i]
            tmp[i] = z[i] + h * acc
        _f4(t + _DC[s] * h, tmp, p, t_a, phi_a, lit, contact, sig, t_base, K, s)
    for i in range(n):
        dz = znew[i] - z[i]
        F[0, i] = dz
        F[1, i] = h * K[0, i] - dz
        F[2, i] = 2.0 * dz - h * (K[12, i] + K[0, i])
        for r in range(4):
            acc = 0.0
            for j in range(16):
                acc += _DD[r, j] * K[j, i]
            F[3 + r, i] = h * acc


# The hot path of the event integrator: _dop853_step and _dop853_dense written out for each
# mode by tools/gen_dop853.py from the tableau above (the zero coefficients left out), below
# between its BEGIN and END lines. The loops above stay as their specification;
# tests/test_physics.py checks that both give the same bits, tests/test_generated.py that the
# block is what the generator writes.
@jit
def _phi_consts(phi_a, lit, I):
    """The constants of :func:`phi_exact` on a light piece: ``(phi_inf, phi_a - phi_inf,
    -(I + 1))`` when lit (zeros in the dark, where they are not used)."""
    if lit:
        phi_inf = I / (I + 1.0)
        return phi_inf, phi_a - phi_inf, -(I + 1.0)
    return 0.0, 0.0, 0.0


@jit
def _rhs_t(x, z0, z1, z2, z3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a):
    """:func:`_f4` in time mode, returning the four derivatives (the same operations)."""
    tau = x - t_a
    if lit:
        phi = phi_inf + dphi * math.exp(nrate * tau)
    else:
        phi = phi_a * math.exp(-tau)
    yddot = -p[G_] - p[BETA_] * z1
    if contact:
        yddot += hertz_force(z0, z2, p[E_])
    rddot = radial_accel(z2, z3, phi, p)
    return z1, yddot, z3, rddot


@jit
def _rhs_s(x, z0, z1, z2, z3, z4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a):
    """:func:`_f4` in contact-boundary mode (``x = sigma``), returning the five derivatives."""
    tau = (t_base + z4) - t_a
    if lit:
        phi = phi_inf + dphi * math.exp(nrate * tau)
    else:
        phi = phi_a * math.exp(-tau)
    yddot = -p[G_] - p[BETA_] * z1
    yddot += (4.0 / 3.0) * p[E_] * math.sqrt(z2) * x * x * x
    rddot = radial_accel(z2, z3, phi, p)
    ft = 2.0 * x / (z3 - z1)
    return z1 * ft, yddot * ft, z3 * ft, rddot * ft, ft


# BEGIN GENERATED by tools/gen_dop853.py from the tableau above: do not edit; run python tools/gen_dop853.py
@jit
def _dop853_step_t(t, z, h, p, t_a, phi_a, lit, contact, K, znew, rtol, atol):
    """:func:`_dop853_step` in time mode (``sig`` False, ``n = 4``), unrolled: the same
    operations in the same order (the zero coefficients of the tableau left out, which adds
    exact zeros to sums that start at +0.0), so the results are bit-identical; ``phi``'s
    constants of the light piece are computed once per step instead of once per stage."""
    phi_inf, dphi, nrate = _phi_consts(phi_a, lit, p[I_])
    z0 = z[0]
    z1 = z[1]
    z2 = z[2]
    z3 = z[3]
    k0_0 = K[0, 0]
    k0_1 = K[0, 1]
    k0_2 = K[0, 2]
    k0_3 = K[0, 3]
    y0 = z0 + h * (0.0 + 0.05260015195876773 * k0_0)
    y1 = z1 + h * (0.0 + 0.05260015195876773 * k0_1)
    y2 = z2 + h * (0.0 + 0.05260015195876773 * k0_2)
    y3 = z3 + h * (0.0 + 0.05260015195876773 * k0_3)
    k1_0, k1_1, k1_2, k1_3 = _rhs_t(t + 0.05260015195876773 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[1, 0] = k1_0
    K[1, 1] = k1_1
    K[1, 2] = k1_2
    K[1, 3] = k1_3
    y0 = z0 + h * (0.0 + 0.0197250569845379 * k0_0 + 0.0591751709536137 * k1_0)
    y1 = z1 + h * (0.0 + 0.0197250569845379 * k0_1 + 0.0591751709536137 * k1_1)
    y2 = z2 + h * (0.0 + 0.0197250569845379 * k0_2 + 0.0591751709536137 * k1_2)
    y3 = z3 + h * (0.0 + 0.0197250569845379 * k0_3 + 0.0591751709536137 * k1_3)
    k2_0, k2_1, k2_2, k2_3 = _rhs_t(t + 0.0789002279381516 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[2, 0] = k2_0
    K[2, 1] = k2_1
    K[2, 2] = k2_2
    K[2, 3] = k2_3
    y0 = z0 + h * (0.0 + 0.02958758547680685 * k0_0 + 0.08876275643042054 * k2_0)
    y1 = z1 + h * (0.0 + 0.02958758547680685 * k0_1 + 0.08876275643042054 * k2_1)
    y2 = z2 + h * (0.0 + 0.02958758547680685 * k0_2 + 0.08876275643042054 * k2_2)
    y3 = z3 + h * (0.0 + 0.02958758547680685 * k0_3 + 0.08876275643042054 * k2_3)
    k3_0, k3_1, k3_2, k3_3 = _rhs_t(t + 0.1183503419072274 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[3, 0] = k3_0
    K[3, 1] = k3_1
    K[3, 2] = k3_2
    K[3, 3] = k3_3
    y0 = z0 + h * (0.0 + 0.2413651341592667 * k0_0 + -0.8845494793282861 * k2_0 + 0.924834003261792 * k3_0)
    y1 = z1 + h * (0.0 + 0.2413651341592667 * k0_1 + -0.8845494793282861 * k2_1 + 0.924834003261792 * k3_1)
    y2 = z2 + h * (0.0 + 0.2413651341592667 * k0_2 + -0.8845494793282861 * k2_2 + 0.924834003261792 * k3_2)
    y3 = z3 + h * (0.0 + 0.2413651341592667 * k0_3 + -0.8845494793282861 * k2_3 + 0.924834003261792 * k3_3)
    k4_0, k4_1, k4_2, k4_3 = _rhs_t(t + 0.2816496580927726 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[4, 0] = k4_0
    K[4, 1] = k4_1
    K[4, 2] = k4_2
    K[4, 3] = k4_3
    y0 = z0 + h * (0.0 + 0.037037037037037035 * k0_0 + 0.17082860872947386 * k3_0 + 0.12546768756682242 * k4_0)
    y1 = z1 + h * (0.0 + 0.037037037037037035 * k0_1 + 0.17082860872947386 * k3_1 + 0.12546768756682242 * k4_1)
    y2 = z2 + h * (0.0 + 0.037037037037037035 * k0_2 + 0.17082860872947386 * k3_2 + 0.12546768756682242 * k4_2)
    y3 = z3 + h * (0.0 + 0.037037037037037035 * k0_3 + 0.17082860872947386 * k3_3 + 0.12546768756682242 * k4_3)
    k5_0, k5_1, k5_2, k5_3 = _rhs_t(t + 0.3333333333333333 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[5, 0] = k5_0
    K[5, 1] = k5_1
    K[5, 2] = k5_2
    K[5, 3] = k5_3
    y0 = z0 + h * (0.0 + 0.037109375 * k0_0 + 0.17025221101954405 * k3_0 + 0.06021653898045596 * k4_0 + -0.017578125 * k5_0)
    y1 = z1 + h * (0.0 + 0.037109375 * k0_1 + 0.17025221101954405 * k3_1 + 0.06021653898045596 * k4_1 + -0.017578125 * k5_1)
    y2 = z2 + h * (0.0 + 0.037109375 * k0_2 + 0.17025221101954405 * k3_2 + 0.06021653898045596 * k4_2 + -0.017578125 * k5_2)
    y3 = z3 + h * (0.0 + 0.037109375 * k0_3 + 0.17025221101954405 * k3_3 + 0.06021653898045596 * k4_3 + -0.017578125 * k5_3)
    k6_0, k6_1, k6_2, k6_3 = _rhs_t(t + 0.25 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[6, 0] = k6_0
    K[6, 1] = k6_1
    K[6, 2] = k6_2
    K[6, 3] = k6_3
    y0 = z0 + h * (0.0 + 0.03709200011850479 * k0_0 + 0.17038392571223998 * k3_0 + 0.10726203044637328 * k4_0 + -0.015319437748624402 * k5_0 + 0.008273789163814023 * k6_0)
    y1 = z1 + h * (0.0 + 0.03709200011850479 * k0_1 + 0.17038392571223998 * k3_1 + 0.10726203044637328 * k4_1 + -0.015319437748624402 * k5_1 + 0.008273789163814023 * k6_1)
    y2 = z2 + h * (0.0 + 0.03709200011850479 * k0_2 + 0.17038392571223998 * k3_2 + 0.10726203044637328 * k4_2 + -0.015319437748624402 * k5_2 + 0.008273789163814023 * k6_2)
    y3 = z3 + h * (0.0 + 0.03709200011850479 * k0_3 + 0.17038392571223998 * k3_3 + 0.10726203044637328 * k4_3 + -0.015319437748624402 * k5_3 + 0.008273789163814023 * k6_3)
    k7_0, k7_1, k7_2, k7_3 = _rhs_t(t + 0.3076923076923077 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[7, 0] = k7_0
    K[7, 1] = k7_1
    K[7, 2] = k7_2
    K[7, 3] = k7_3
    y0 = z0 + h * (0.0 + 0.6241109587160757 * k0_0 + -3.3608926294469414 * k3_0 + -0.868219346841726 * k4_0 + 27.59209969944671 * k5_0 + 20.154067550477894 * k6_0 + -43.48988418106996 * k7_0)
    y1 = z1 + h * (0.0 + 0.6241109587160757 * k0_1 + -3.3608926294469414 * k3_1 + -0.868219346841726 * k4_1 + 27.59209969944671 * k5_1 + 20.154067550477894 * k6_1 + -43.48988418106996 * k7_1)
    y2 = z2 + h * (0.0 + 0.6241109587160757 * k0_2 + -3.3608926294469414 * k3_2 + -0.868219346841726 * k4_2 + 27.59209969944671 * k5_2 + 20.154067550477894 * k6_2 + -43.48988418106996 * k7_2)
    y3 = z3 + h * (0.0 + 0.6241109587160757 * k0_3 + -3.3608926294469414 * k3_3 + -0.868219346841726 * k4_3 + 27.59209969944671 * k5_3 + 20.154067550477894 * k6_3 + -43.48988418106996 * k7_3)
    k8_0, k8_1, k8_2, k8_3 = _rhs_t(t + 0.6512820512820513 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[8, 0] = k8_0
    K[8, 1] = k8_1
    K[8, 2] = k8_2
    K[8, 3] = k8_3
    y0 = z0 + h * (0.0 + 0.47766253643826434 * k0_0 + -2.4881146199716677 * k3_0 + -0.590290826836843 * k4_0 + 21.230051448181193 * k5_0 + 15.279233632882423 * k6_0 + -33.28821096898486 * k7_0 + -0.020331201708508627 * k8_0)
    y1 = z1 + h * (0.0 + 0.47766253643826434 * k0_1 + -2.4881146199716677 * k3_1 + -0.590290826836843 * k4_1 + 21.230051448181193 * k5_1 + 15.279233632882423 * k6_1 + -33.28821096898486 * k7_1 + -0.020331201708508627 * k8_1)
    y2 = z2 + h * (0.0 + 0.47766253643826434 * k0_2 + -2.4881146199716677 * k3_2 + -0.590290826836843 * k4_2 + 21.230051448181193 * k5_2 + 15.279233632882423 * k6_2 + -33.28821096898486 * k7_2 + -0.020331201708508627 * k8_2)
    y3 = z3 + h * (0.0 + 0.47766253643826434 * k0_3 + -2.4881146199716677 * k3_3 + -0.590290826836843 * k4_3 + 21.230051448181193 * k5_3 + 15.279233632882423 * k6_3 + -33.28821096898486 * k7_3 + -0.020331201708508627 * k8_3)
    k9_0, k9_1, k9_2, k9_3 = _rhs_t(t + 0.6 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[9, 0] = k9_0
    K[9, 1] = k9_1
    K[9, 2] = k9_2
    K[9, 3] = k9_3
    y0 = z0 + h * (0.0 + -0.9371424300859873 * k0_0 + 5.186372428844064 * k3_0 + 1.0914373489967295 * k4_0 + -8.149787010746927 * k5_0 + -18.52006565999696 * k6_0 + 22.739487099350505 * k7_0 + 2.4936055526796523 * k8_0 + -3.0467644718982196 * k9_0)
    y1 = z1 + h * (0.0 + -0.9371424300859873 * k0_1 + 5.186372428844064 * k3_1 + 1.0914373489967295 * k4_1 + -8.149787010746927 * k5_1 + -18.52006565999696 * k6_1 + 22.739487099350505 * k7_1 + 2.4936055526796523 * k8_1 + -3.0467644718982196 * k9_1)
    y2 = z2 + h * (0.0 + -0.9371424300859873 * k0_2 + 5.186372428844064 * k3_2 + 1.0914373489967295 * k4_2 + -8.149787010746927 * k5_2 + -18.52006565999696 * k6_2 + 22.739487099350505 * k7_2 + 2.4936055526796523 * k8_2 + -3.0467644718982196 * k9_2)
    y3 = z3 + h * (0.0 + -0.9371424300859873 * k0_3 + 5.186372428844064 * k3_3 + 1.0914373489967295 * k4_3 + -8.149787010746927 * k5_3 + -18.52006565999696 * k6_3 + 22.739487099350505 * k7_3 + 2.4936055526796523 * k8_3 + -3.0467644718982196 * k9_3)
    k10_0, k10_1, k10_2, k10_3 = _rhs_t(t + 0.8571428571428571 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[10, 0] = k10_0
    K[10, 1] = k10_1
    K[10, 2] = k10_2
    K[10, 3] = k10_3
    y0 = z0 + h * (0.0 + 2.273310147516538 * k0_0 + -10.53449546673725 * k3_0 + -2.0008720582248625 * k4_0 + -17.9589318631188 * k5_0 + 27.94888452941996 * k6_0 + -2.8589982771350235 * k7_0 + -8.87285693353063 * k8_0 + 12.360567175794303 * k9_0 + 0.6433927460157636 * k10_0)
    y1 = z1 + h * (0.0 + 2.273310147516538 * k0_1 + -10.53449546673725 * k3_1 + -2.0008720582248625 * k4_1 + -17.9589318631188 * k5_1 + 27.94888452941996 * k6_1 + -2.8589982771350235 * k7_1 + -8.87285693353063 * k8_1 + 12.360567175794303 * k9_1 + 0.6433927460157636 * k10_1)
    y2 = z2 + h * (0.0 + 2.273310147516538 * k0_2 + -10.53449546673725 * k3_2 + -2.0008720582248625 * k4_2 + -17.9589318631188 * k5_2 + 27.94888452941996 * k6_2 + -2.8589982771350235 * k7_2 + -8.87285693353063 * k8_2 + 12.360567175794303 * k9_2 + 0.6433927460157636 * k10_2)
    y3 = z3 + h * (0.0 + 2.273310147516538 * k0_3 + -10.53449546673725 * k3_3 + -2.0008720582248625 * k4_3 + -17.9589318631188 * k5_3 + 27.94888452941996 * k6_3 + -2.8589982771350235 * k7_3 + -8.87285693353063 * k8_3 + 12.360567175794303 * k9_3 + 0.6433927460157636 * k10_3)
    k11_0, k11_1, k11_2, k11_3 = _rhs_t(t + 1.0 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[11, 0] = k11_0
    K[11, 1] = k11_1
    K[11, 2] = k11_2
    K[11, 3] = k11_3
    n0 = z0 + h * (0.0 + 0.054293734116568765 * k0_0 + 4.450312892752409 * k5_0 + 1.8915178993145003 * k6_0 + -5.801203960010585 * k7_0 + 0.3111643669578199 * k8_0 + -0.1521609496625161 * k9_0 + 0.20136540080403034 * k10_0 + 0.04471061572777259 * k11_0)
    znew[0] = n0
    n1 = z1 + h * (0.0 + 0.054293734116568765 * k0_1 + 4.450312892752409 * k5_1 + 1.8915178993145003 * k6_1 + -5.801203960010585 * k7_1 + 0.3111643669578199 * k8_1 + -0.1521609496625161 * k9_1 + 0.20136540080403034 * k10_1 + 0.04471061572777259 * k11_1)
    znew[1] = n1
    n2 = z2 + h * (0.0 + 0.054293734116568765 * k0_2 + 4.450312892752409 * k5_2 + 1.8915178993145003 * k6_2 + -5.801203960010585 * k7_2 + 0.3111643669578199 * k8_2 + -0.1521609496625161 * k9_2 + 0.20136540080403034 * k10_2 + 0.04471061572777259 * k11_2)
    znew[2] = n2
    n3 = z3 + h * (0.0 + 0.054293734116568765 * k0_3 + 4.450312892752409 * k5_3 + 1.8915178993145003 * k6_3 + -5.801203960010585 * k7_3 + 0.3111643669578199 * k8_3 + -0.1521609496625161 * k9_3 + 0.20136540080403034 * k10_3 + 0.04471061572777259 * k11_3)
    znew[3] = n3
    k12_0, k12_1, k12_2, k12_3 = _rhs_t(t + h, n0, n1, n2, n3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[12, 0] = k12_0
    K[12, 1] = k12_1
    K[12, 2] = k12_2
    K[12, 3] = k12_3
    e5 = 0.0
    e3 = 0.0
    sc = atol + rtol * max(abs(z0), abs(n0))
    a5 = (0.0 + 0.01312004499419488 * k0_0 + -1.2251564463762044 * k5_0 + -0.4957589496572502 * k6_0 + 1.6643771824549864 * k7_0 + -0.35032884874997366 * k8_0 + 0.3341791187130175 * k9_0 + 0.08192320648511571 * k10_0 + -0.022355307863886294 * k11_0) / sc
    a3 = (0.0 + -0.18980075407240762 * k0_0 + 4.450312892752409 * k5_0 + 1.8915178993145003 * k6_0 + -5.801203960010585 * k7_0 + -0.4226823213237919 * k8_0 + -0.1521609496625161 * k9_0 + 0.20136540080403034 * k10_0 + 0.02265179219836082 * k11_0) / sc
    e5 += a5 * a5
    e3 += a3 * a3
    sc = atol + rtol * max(abs(z1), abs(n1))
    a5 = (0.0 + 0.01312004499419488 * k0_1 + -1.2251564463762044 * k5_1 + -0.4957589496572502 * k6_1 + 1.6643771824549864 * k7_1 + -0.35032884874997366 * k8_1 + 0.3341791187130175 * k9_1 + 0.08192320648511571 * k10_1 + -0.022355307863886294 * k11_1) / sc
    a3 = (0.0 + -0.18980075407240762 * k0_1 + 4.450312892752409 * k5_1 + 1.8915178993145003 * k6_1 + -5.801203960010585 * k7_1 + -0.4226823213237919 * k8_1 + -0.1521609496625161 * k9_1 + 0.20136540080403034 * k10_1 + 0.02265179219836082 * k11_1) / sc
    e5 += a5 * a5
    e3 += a3 * a3
    sc = atol + rtol * max(abs(z2), abs(n2))
    a5 = (0.0 + 0.01312004499419488 * k0_2 + -1.2251564463762044 * k5_2 + -0.4957589496572502 * k6_2 + 1.6643771824549864 * k7_2 + -0.35032884874997366 * k8_2 + 0.3341791187130175 * k9_2 + 0.08192320648511571 * k10_2 + -0.022355307863886294 * k11_2) / sc
    a3 = (0.0 + -0.18980075407240762 * k0_2 + 4.450312892752409 * k5_2 + 1.8915178993145003 * k6_2 + -5.801203960010585 * k7_2 + -0.4226823213237919 * k8_2 + -0.1521609496625161 * k9_2 + 0.20136540080403034 * k10_2 + 0.02265179219836082 * k11_2) / sc
    e5 += a5 * a5
    e3 += a3 * a3
    sc = atol + rtol * max(abs(z3), abs(n3))
    a5 = (0.0 + 0.01312004499419488 * k0_3 + -1.2251564463762044 * k5_3 + -0.4957589496572502 * k6_3 + 1.6643771824549864 * k7_3 + -0.35032884874997366 * k8_3 + 0.3341791187130175 * k9_3 + 0.08192320648511571 * k10_3 + -0.022355307863886294 * k11_3) / sc
    a3 = (0.0 + -0.18980075407240762 * k0_3 + 4.450312892752409 * k5_3 + 1.8915178993145003 * k6_3 + -5.801203960010585 * k7_3 + -0.4226823213237919 * k8_3 + -0.1521609496625161 * k9_3 + 0.20136540080403034 * k10_3 + 0.02265179219836082 * k11_3) / sc
    e5 += a5 * a5
    e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * 4)


@jit
def _dop853_dense_t(t, z, h, znew, p, t_a, phi_a, lit, contact, K, F):
    """:func:`_dop853_dense` for :func:`_dop853_step_t`, unrolled (bit-identical)."""
    phi_inf, dphi, nrate = _phi_consts(phi_a, lit, p[I_])
    z0 = z[0]
    z1 = z[1]
    z2 = z[2]
    z3 = z[3]
    k0_0 = K[0, 0]
    k0_1 = K[0, 1]
    k0_2 = K[0, 2]
    k0_3 = K[0, 3]
    k1_0 = K[1, 0]
    k1_1 = K[1, 1]
    k1_2 = K[1, 2]
    k1_3 = K[1, 3]
    k2_0 = K[2, 0]
    k2_1 = K[2, 1]
    k2_2 = K[2, 2]
    k2_3 = K[2, 3]
    k3_0 = K[3, 0]
    k3_1 = K[3, 1]
    k3_2 = K[3, 2]
    k3_3 = K[3, 3]
    k4_0 = K[4, 0]
    k4_1 = K[4, 1]
    k4_2 = K[4, 2]
    k4_3 = K[4, 3]
    k5_0 = K[5, 0]
    k5_1 = K[5, 1]
    k5_2 = K[5, 2]
    k5_3 = K[5, 3]
    k6_0 = K[6, 0]
    k6_1 = K[6, 1]
    k6_2 = K[6, 2]
    k6_3 = K[6, 3]
    k7_0 = K[7, 0]
    k7_1 = K[7, 1]
    k7_2 = K[7, 2]
    k7_3 = K[7, 3]
    k8_0 = K[8, 0]
    k8_1 = K[8, 1]
    k8_2 = K[8, 2]
    k8_3 = K[8, 3]
    k9_0 = K[9, 0]
    k9_1 = K[9, 1]
    k9_2 = K[9, 2]
    k9_3 = K[9, 3]
    k10_0 = K[10, 0]
    k10_1 = K[10, 1]
    k10_2 = K[10, 2]
    k10_3 = K[10, 3]
    k11_0 = K[11, 0]
    k11_1 = K[11, 1]
    k11_2 = K[11, 2]
    k11_3 = K[11, 3]
    k12_0 = K[12, 0]
    k12_1 = K[12, 1]
    k12_2 = K[12, 2]
    k12_3 = K[12, 3]
    y0 = z0 + h * (0.0 + 0.056167502283047954 * k0_0 + 0.25350021021662483 * k6_0 + -0.2462390374708025 * k7_0 + -0.12419142326381637 * k8_0 + 0.15329179827876568 * k9_0 + 0.00820105229563469 * k10_0 + 0.007567897660545699 * k11_0 + -0.008298 * k12_0)
    y1 = z1 + h * (0.0 + 0.056167502283047954 * k0_1 + 0.25350021021662483 * k6_1 + -0.2462390374708025 * k7_1 + -0.12419142326381637 * k8_1 + 0.15329179827876568 * k9_1 + 0.00820105229563469 * k10_1 + 0.007567897660545699 * k11_1 + -0.008298 * k12_1)
    y2 = z2 + h * (0.0 + 0.056167502283047954 * k0_2 + 0.25350021021662483 * k6_2 + -0.2462390374708025 * k7_2 + -0.12419142326381637 * k8_2 + 0.15329179827876568 * k9_2 + 0.00820105229563469 * k10_2 + 0.007567897660545699 * k11_2 + -0.008298 * k12_2)
    y3 = z3 + h * (0.0 + 0.056167502283047954 * k0_3 + 0.25350021021662483 * k6_3 + -0.2462390374708025 * k7_3 + -0.12419142326381637 * k8_3 + 0.15329179827876568 * k9_3 + 0.00820105229563469 * k10_3 + 0.007567897660545699 * k11_3 + -0.008298 * k12_3)
    k13_0, k13_1, k13_2, k13_3 = _rhs_t(t + 0.1 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[13, 0] = k13_0
    K[13, 1] = k13_1
    K[13, 2] = k13_2
    K[13, 3] = k13_3
    y0 = z0 + h * (0.0 + 0.03183464816350214 * k0_0 + 0.028300909672366776 * k5_0 + 0.053541988307438566 * k6_0 + -0.05492374857139099 * k7_0 + -0.00010834732869724932 * k10_0 + 0.0003825710908356584 * k11_0 + -0.00034046500868740456 * k12_0 + 0.1413124436746325 * k13_0)
    y1 = z1 + h * (0.0 + 0.03183464816350214 * k0_1 + 0.028300909672366776 * k5_1 + 0.053541988307438566 * k6_1 + -0.05492374857139099 * k7_1 + -0.00010834732869724932 * k10_1 + 0.0003825710908356584 * k11_1 + -0.00034046500868740456 * k12_1 + 0.1413124436746325 * k13_1)
    y2 = z2 + h * (0.0 + 0.03183464816350214 * k0_2 + 0.028300909672366776 * k5_2 + 0.053541988307438566 * k6_2 + -0.05492374857139099 * k7_2 + -0.00010834732869724932 * k10_2 + 0.0003825710908356584 * k11_2 + -0.00034046500868740456 * k12_2 + 0.1413124436746325 * k13_2)
    y3 = z3 + h * (0.0 + 0.03183464816350214 * k0_3 + 0.028300909672366776 * k5_3 + 0.053541988307438566 * k6_3 + -0.05492374857139099 * k7_3 + -0.00010834732869724932 * k10_3 + 0.0003825710908356584 * k11_3 + -0.00034046500868740456 * k12_3 + 0.1413124436746325 * k13_3)
    k14_0, k14_1, k14_2, k14_3 = _rhs_t(t + 0.2 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[14, 0] = k14_0
    K[14, 1] = k14_1
    K[14, 2] = k14_2
    K[14, 3] = k14_3
    y0 = z0 + h * (0.0 + -0.42889630158379194 * k0_0 + -4.697621415361164 * k5_0 + 7.683421196062599 * k6_0 + 4.06898981839711 * k7_0 + 0.3567271874552811 * k8_0 + -0.0013990241651590145 * k12_0 + 2.9475147891527724 * k13_0 + -9.15095847217987 * k14_0)
    y1 = z1 + h * (0.0 + -0.42889630158379194 * k0_1 + -4.697621415361164 * k5_1 + 7.683421196062599 * k6_1 + 4.06898981839711 * k7_1 + 0.3567271874552811 * k8_1 + -0.0013990241651590145 * k12_1 + 2.9475147891527724 * k13_1 + -9.15095847217987 * k14_1)
    y2 = z2 + h * (0.0 + -0.42889630158379194 * k0_2 + -4.697621415361164 * k5_2 + 7.683421196062599 * k6_2 + 4.06898981839711 * k7_2 + 0.3567271874552811 * k8_2 + -0.0013990241651590145 * k12_2 + 2.9475147891527724 * k13_2 + -9.15095847217987 * k14_2)
    y3 = z3 + h * (0.0 + -0.42889630158379194 * k0_3 + -4.697621415361164 * k5_3 + 7.683421196062599 * k6_3 + 4.06898981839711 * k7_3 + 0.3567271874552811 * k8_3 + -0.0013990241651590145 * k12_3 + 2.9475147891527724 * k13_3 + -9.15095847217987 * k14_3)
    k15_0, k15_1, k15_2, k15_3 = _rhs_t(t + 0.7777777777777778 * h, y0, y1, y2, y3, p, t_a, lit, contact, phi_inf, dphi, nrate, phi_a)
    K[15, 0] = k15_0
    K[15, 1] = k15_1
    K[15, 2] = k15_2
    K[15, 3] = k15_3
    dz = znew[0] - z0
    F[0, 0] = dz
    F[1, 0] = h * k0_0 - dz
    F[2, 0] = 2.0 * dz - h * (k12_0 + k0_0)
    F[3, 0] = h * (0.0 + -8.428938276109013 * k0_0 + 0.5667149535193777 * k5_0 + -3.0689499459498917 * k6_0 + 2.38466765651207 * k7_0 + 2.117034582445028 * k8_0 + -0.871391583777973 * k9_0 + 2.2404374302607883 * k10_0 + 0.6315787787694688 * k11_0 + -0.08899033645133331 * k12_0 + 18.148505520854727 * k13_0 + -9.194632392478356 * k14_0 + -4.436036387594894 * k15_0)
    F[4, 0] = h * (0.0 + 10.427508642579134 * k0_0 + 242.28349177525817 * k5_0 + 165.20045171727028 * k6_0 + -374.5467547226902 * k7_0 + -22.113666853125306 * k8_0 + 7.733432668472264 * k9_0 + -30.674084731089398 * k10_0 + -9.332130526430229 * k11_0 + 15.697238121770845 * k12_0 + -31.139403219565178 * k13_0 + -9.35292435884448 * k14_0 + 35.81684148639408 * k15_0)
    F[5, 0] = h * (0.0 + 19.985053242002433 * k0_0 + -387.0373087493518 * k5_0 + -189.17813819516758 * k6_0 + 527.8081592054236 * k7_0 + -11.57390253995963 * k8_0 + 6.8812326946963 * k9_0 + -1.0006050966910838 * k10_0 + 0.7777137798053443 * k11_0 + -2.778205752353508 * k12_0 + -60.19669523126412 * k13_0 + 84.32040550667716 * k14_0 + 11.99229113618279 * k15_0)
    F[6, 0] = h * (0.0 + -25.69393346270375 * k0_0 + -154.18974869023643 * k5_0 + -231.5293791760455 * k6_0 + 357.6391179106141 * k7_0 + 93.40532418362432 * k8_0 + -37.45832313645163 * k9_0 + 104.0996495089623 * k10_0 + 29.8402934266605 * k11_0 + -43.53345659001114 * k12_0 + 96.32455395918828 * k13_0 + -39.17726167561544 * k14_0 + -149.72683625798564 * k15_0)
    dz = znew[1] - z1
    F[0, 1] = dz
    F[1, 1] = h * k0_1 - dz
    F[2, 1] = 2.0 * dz - h * (k12_1 + k0_1)
    F[3, 1] = h * (0.0 + -8.428938276109013 * k0_1 + 0.5667149535193777 * k5_1 + -3.0689499459498917 * k6_1 + 2.38466765651207 * k7_1 + 2.117034582445028 * k8_1 + -0.871391583777973 * k9_1 + 2.2404374302607883 * k10_1 + 0.6315787787694688 * k11_1 + -0.08899033645133331 * k12_1 + 18.148505520854727 * k13_1 + -9.194632392478356 * k14_1 + -4.436036387594894 * k15_1)
    F[4, 1] = h * (0.0 + 10.427508642579134 * k0_1 + 242.28349177525817 * k5_1 + 165.20045171727028 * k6_1 + -374.5467547226902 * k7_1 + -22.113666853125306 * k8_1 + 7.733432668472264 * k9_1 + -30.674084731089398 * k10_1 + -9.332130526430229 * k11_1 + 15.697238121770845 * k12_1 + -31.139403219565178 * k13_1 + -9.35292435884448 * k14_1 + 35.81684148639408 * k15_1)
    F[5, 1] = h * (0.0 + 19.985053242002433 * k0_1 + -387.0373087493518 * k5_1 + -189.17813819516758 * k6_1 + 527.8081592054236 * k7_1 + -11.57390253995963 * k8_1 + 6.8812326946963 * k9_1 + -1.0006050966910838 * k10_1 + 0.7777137798053443 * k11_1 + -2.778205752353508 * k12_1 + -60.19669523126412 * k13_1 + 84.32040550667716 * k14_1 + 11.99229113618279 * k15_1)
    F[6, 1] = h * (0.0 + -25.69393346270375 * k0_1 + -154.18974869023643 * k5_1 + -231.5293791760455 * k6_1 + 357.6391179106141 * k7_1 + 93.40532418362432 * k8_1 + -37.45832313645163 * k9_1 + 104.0996495089623 * k10_1 + 29.8402934266605 * k11_1 + -43.53345659001114 * k12_1 + 96.32455395918828 * k13_1 + -39.17726167561544 * k14_1 + -149.72683625798564 * k15_1)
    dz = znew[2] - z2
    F[0, 2] = dz
    F[1, 2] = h * k0_2 - dz
    F[2, 2] = 2.0 * dz - h * (k12_2 + k0_2)
    F[3, 2] = h * (0.0 + -8.428938276109013 * k0_2 + 0.5667149535193777 * k5_2 + -3.0689499459498917 * k6_2 + 2.38466765651207 * k7_2 + 2.117034582445028 * k8_2 + -0.871391583777973 * k9_2 + 2.2404374302607883 * k10_2 + 0.6315787787694688 * k11_2 + -0.08899033645133331 * k12_2 + 18.148505520854727 * k13_2 + -9.194632392478356 * k14_2 + -4.436036387594894 * k15_2)
    F[4, 2] = h * (0.0 + 10.427508642579134 * k0_2 + 242.28349177525817 * k5_2 + 165.20045171727028 * k6_2 + -374.5467547226902 * k7_2 + -22.113666853125306 * k8_2 + 7.733432668472264 * k9_2 + -30.674084731089398 * k10_2 + -9.332130526430229 * k11_2 + 15.697238121770845 * k12_2 + -31.139403219565178 * k13_2 + -9.35292435884448 * k14_2 + 35.81684148639408 * k15_2)
    F[5, 2] = h * (0.0 + 19.985053242002433 * k0_2 + -387.0373087493518 * k5_2 + -189.17813819516758 * k6_2 + 527.8081592054236 * k7_2 + -11.57390253995963 * k8_2 + 6.8812326946963 * k9_2 + -1.0006050966910838 * k10_2 + 0.7777137798053443 * k11_2 + -2.778205752353508 * k12_2 + -60.19669523126412 * k13_2 + 84.32040550667716 * k14_2 + 11.99229113618279 * k15_2)
    F[6, 2] = h * (0.0 + -25.69393346270375 * k0_2 + -154.18974869023643 * k5_2 + -231.5293791760455 * k6_2 + 357.6391179106141 * k7_2 + 93.40532418362432 * k8_2 + -37.45832313645163 * k9_2 + 104.0996495089623 * k10_2 + 29.8402934266605 * k11_2 + -43.53345659001114 * k12_2 + 96.32455395918828 * k13_2 + -39.17726167561544 * k14_2 + -149.72683625798564 * k15_2)
    dz = znew[3] - z3
    F[0, 3] = dz
    F[1, 3] = h * k0_3 - dz
    F[2, 3] = 2.0 * dz - h * (k12_3 + k0_3)
    F[3, 3] = h * (0.0 + -8.428938276109013 * k0_3 + 0.5667149535193777 * k5_3 + -3.0689499459498917 * k6_3 + 2.38466765651207 * k7_3 + 2.117034582445028 * k8_3 + -0.871391583777973 * k9_3 + 2.2404374302607883 * k10_3 + 0.6315787787694688 * k11_3 + -0.08899033645133331 * k12_3 + 18.148505520854727 * k13_3 + -9.194632392478356 * k14_3 + -4.436036387594894 * k15_3)
    F[4, 3] = h * (0.0 + 10.427508642579134 * k0_3 + 242.28349177525817 * k5_3 + 165.20045171727028 * k6_3 + -374.5467547226902 * k7_3 + -22.113666853125306 * k8_3 + 7.733432668472264 * k9_3 + -30.674084731089398 * k10_3 + -9.332130526430229 * k11_3 + 15.697238121770845 * k12_3 + -31.139403219565178 * k13_3 + -9.35292435884448 * k14_3 + 35.81684148639408 * k15_3)
    F[5, 3] = h * (0.0 + 19.985053242002433 * k0_3 + -387.0373087493518 * k5_3 + -189.17813819516758 * k6_3 + 527.8081592054236 * k7_3 + -11.57390253995963 * k8_3 + 6.8812326946963 * k9_3 + -1.0006050966910838 * k10_3 + 0.7777137798053443 * k11_3 + -2.778205752353508 * k12_3 + -60.19669523126412 * k13_3 + 84.32040550667716 * k14_3 + 11.99229113618279 * k15_3)
    F[6, 3] = h * (0.0 + -25.69393346270375 * k0_3 + -154.18974869023643 * k5_3 + -231.5293791760455 * k6_3 + 357.6391179106141 * k7_3 + 93.40532418362432 * k8_3 + -37.45832313645163 * k9_3 + 104.0996495089623 * k10_3 + 29.8402934266605 * k11_3 + -43.53345659001114 * k12_3 + 96.32455395918828 * k13_3 + -39.17726167561544 * k14_3 + -149.72683625798564 * k15_3)


@jit
def _dop853_step_s(t, z, h, p, t_a, phi_a, lit, t_base, K, znew, rtol, atol):
    """:func:`_dop853_step` in contact-boundary mode (``sig`` True, ``n = 5``), unrolled: the same
    operations in the same order (the zero coefficients of the tableau left out, which adds
    exact zeros to sums that start at +0.0), so the results are bit-identical; ``phi``'s
    constants of the light piece are computed once per step instead of once per stage."""
    phi_inf, dphi, nrate = _phi_consts(phi_a, lit, p[I_])
    z0 = z[0]
    z1 = z[1]
    z2 = z[2]
    z3 = z[3]
    z4 = z[4]
    k0_0 = K[0, 0]
    k0_1 = K[0, 1]
    k0_2 = K[0, 2]
    k0_3 = K[0, 3]
    k0_4 = K[0, 4]
    y0 = z0 + h * (0.0 + 0.05260015195876773 * k0_0)
    y1 = z1 + h * (0.0 + 0.05260015195876773 * k0_1)
    y2 = z2 + h * (0.0 + 0.05260015195876773 * k0_2)
    y3 = z3 + h * (0.0 + 0.05260015195876773 * k0_3)
    y4 = z4 + h * (0.0 + 0.05260015195876773 * k0_4)
    k1_0, k1_1, k1_2, k1_3, k1_4 = _rhs_s(t + 0.05260015195876773 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[1, 0] = k1_0
    K[1, 1] = k1_1
    K[1, 2] = k1_2
    K[1, 3] = k1_3
    K[1, 4] = k1_4
    y0 = z0 + h * (0.0 + 0.0197250569845379 * k0_0 + 0.0591751709536137 * k1_0)
    y1 = z1 + h * (0.0 + 0.0197250569845379 * k0_1 + 0.0591751709536137 * k1_1)
    y2 = z2 + h * (0.0 + 0.0197250569845379 * k0_2 + 0.0591751709536137 * k1_2)
    y3 = z3 + h * (0.0 + 0.0197250569845379 * k0_3 + 0.0591751709536137 * k1_3)
    y4 = z4 + h * (0.0 + 0.0197250569845379 * k0_4 + 0.0591751709536137 * k1_4)
    k2_0, k2_1, k2_2, k2_3, k2_4 = _rhs_s(t + 0.0789002279381516 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[2, 0] = k2_0
    K[2, 1] = k2_1
    K[2, 2] = k2_2
    K[2, 3] = k2_3
    K[2, 4] = k2_4
    y0 = z0 + h * (0.0 + 0.02958758547680685 * k0_0 + 0.08876275643042054 * k2_0)
    y1 = z1 + h * (0.0 + 0.02958758547680685 * k0_1 + 0.08876275643042054 * k2_1)
    y2 = z2 + h * (0.0 + 0.02958758547680685 * k0_2 + 0.08876275643042054 * k2_2)
    y3 = z3 + h * (0.0 + 0.02958758547680685 * k0_3 + 0.08876275643042054 * k2_3)
    y4 = z4 + h * (0.0 + 0.02958758547680685 * k0_4 + 0.08876275643042054 * k2_4)
    k3_0, k3_1, k3_2, k3_3, k3_4 = _rhs_s(t + 0.1183503419072274 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[3, 0] = k3_0
    K[3, 1] = k3_1
    K[3, 2] = k3_2
    K[3, 3] = k3_3
    K[3, 4] = k3_4
    y0 = z0 + h * (0.0 + 0.2413651341592667 * k0_0 + -0.8845494793282861 * k2_0 + 0.924834003261792 * k3_0)
    y1 = z1 + h * (0.0 + 0.2413651341592667 * k0_1 + -0.8845494793282861 * k2_1 + 0.924834003261792 * k3_1)
    y2 = z2 + h * (0.0 + 0.2413651341592667 * k0_2 + -0.8845494793282861 * k2_2 + 0.924834003261792 * k3_2)
    y3 = z3 + h * (0.0 + 0.2413651341592667 * k0_3 + -0.8845494793282861 * k2_3 + 0.924834003261792 * k3_3)
    y4 = z4 + h * (0.0 + 0.2413651341592667 * k0_4 + -0.8845494793282861 * k2_4 + 0.924834003261792 * k3_4)
    k4_0, k4_1, k4_2, k4_3, k4_4 = _rhs_s(t + 0.2816496580927726 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[4, 0] = k4_0
    K[4, 1] = k4_1
    K[4, 2] = k4_2
    K[4, 3] = k4_3
    K[4, 4] = k4_4
    y0 = z0 + h * (0.0 + 0.037037037037037035 * k0_0 + 0.17082860872947386 * k3_0 + 0.12546768756682242 * k4_0)
    y1 = z1 + h * (0.0 + 0.037037037037037035 * k0_1 + 0.17082860872947386 * k3_1 + 0.12546768756682242 * k4_1)
    y2 = z2 + h * (0.0 + 0.037037037037037035 * k0_2 + 0.17082860872947386 * k3_2 + 0.12546768756682242 * k4_2)
    y3 = z3 + h * (0.0 + 0.037037037037037035 * k0_3 + 0.17082860872947386 * k3_3 + 0.12546768756682242 * k4_3)
    y4 = z4 + h * (0.0 + 0.037037037037037035 * k0_4 + 0.17082860872947386 * k3_4 + 0.12546768756682242 * k4_4)
    k5_0, k5_1, k5_2, k5_3, k5_4 = _rhs_s(t + 0.3333333333333333 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[5, 0] = k5_0
    K[5, 1] = k5_1
    K[5, 2] = k5_2
    K[5, 3] = k5_3
    K[5, 4] = k5_4
    y0 = z0 + h * (0.0 + 0.037109375 * k0_0 + 0.17025221101954405 * k3_0 + 0.06021653898045596 * k4_0 + -0.017578125 * k5_0)
    y1 = z1 + h * (0.0 + 0.037109375 * k0_1 + 0.17025221101954405 * k3_1 + 0.06021653898045596 * k4_1 + -0.017578125 * k5_1)
    y2 = z2 + h * (0.0 + 0.037109375 * k0_2 + 0.17025221101954405 * k3_2 + 0.06021653898045596 * k4_2 + -0.017578125 * k5_2)
    y3 = z3 + h * (0.0 + 0.037109375 * k0_3 + 0.17025221101954405 * k3_3 + 0.06021653898045596 * k4_3 + -0.017578125 * k5_3)
    y4 = z4 + h * (0.0 + 0.037109375 * k0_4 + 0.17025221101954405 * k3_4 + 0.06021653898045596 * k4_4 + -0.017578125 * k5_4)
    k6_0, k6_1, k6_2, k6_3, k6_4 = _rhs_s(t + 0.25 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[6, 0] = k6_0
    K[6, 1] = k6_1
    K[6, 2] = k6_2
    K[6, 3] = k6_3
    K[6, 4] = k6_4
    y0 = z0 + h * (0.0 + 0.03709200011850479 * k0_0 + 0.17038392571223998 * k3_0 + 0.10726203044637328 * k4_0 + -0.015319437748624402 * k5_0 + 0.008273789163814023 * k6_0)
    y1 = z1 + h * (0.0 + 0.03709200011850479 * k0_1 + 0.17038392571223998 * k3_1 + 0.10726203044637328 * k4_1 + -0.015319437748624402 * k5_1 + 0.008273789163814023 * k6_1)
    y2 = z2 + h * (0.0 + 0.03709200011850479 * k0_2 + 0.17038392571223998 * k3_2 + 0.10726203044637328 * k4_2 + -0.015319437748624402 * k5_2 + 0.008273789163814023 * k6_2)
    y3 = z3 + h * (0.0 + 0.03709200011850479 * k0_3 + 0.17038392571223998 * k3_3 + 0.10726203044637328 * k4_3 + -0.015319437748624402 * k5_3 + 0.008273789163814023 * k6_3)
    y4 = z4 + h * (0.0 + 0.03709200011850479 * k0_4 + 0.17038392571223998 * k3_4 + 0.10726203044637328 * k4_4 + -0.015319437748624402 * k5_4 + 0.008273789163814023 * k6_4)
    k7_0, k7_1, k7_2, k7_3, k7_4 = _rhs_s(t + 0.3076923076923077 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[7, 0] = k7_0
    K[7, 1] = k7_1
    K[7, 2] = k7_2
    K[7, 3] = k7_3
    K[7, 4] = k7_4
    y0 = z0 + h * (0.0 + 0.6241109587160757 * k0_0 + -3.3608926294469414 * k3_0 + -0.868219346841726 * k4_0 + 27.59209969944671 * k5_0 + 20.154067550477894 * k6_0 + -43.48988418106996 * k7_0)
    y1 = z1 + h * (0.0 + 0.6241109587160757 * k0_1 + -3.3608926294469414 * k3_1 + -0.868219346841726 * k4_1 + 27.59209969944671 * k5_1 + 20.154067550477894 * k6_1 + -43.48988418106996 * k7_1)
    y2 = z2 + h * (0.0 + 0.6241109587160757 * k0_2 + -3.3608926294469414 * k3_2 + -0.868219346841726 * k4_2 + 27.59209969944671 * k5_2 + 20.154067550477894 * k6_2 + -43.48988418106996 * k7_2)
    y3 = z3 + h * (0.0 + 0.6241109587160757 * k0_3 + -3.3608926294469414 * k3_3 + -0.868219346841726 * k4_3 + 27.59209969944671 * k5_3 + 20.154067550477894 * k6_3 + -43.48988418106996 * k7_3)
    y4 = z4 + h * (0.0 + 0.6241109587160757 * k0_4 + -3.3608926294469414 * k3_4 + -0.868219346841726 * k4_4 + 27.59209969944671 * k5_4 + 20.154067550477894 * k6_4 + -43.48988418106996 * k7_4)
    k8_0, k8_1, k8_2, k8_3, k8_4 = _rhs_s(t + 0.6512820512820513 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[8, 0] = k8_0
    K[8, 1] = k8_1
    K[8, 2] = k8_2
    K[8, 3] = k8_3
    K[8, 4] = k8_4
    y0 = z0 + h * (0.0 + 0.47766253643826434 * k0_0 + -2.4881146199716677 * k3_0 + -0.590290826836843 * k4_0 + 21.230051448181193 * k5_0 + 15.279233632882423 * k6_0 + -33.28821096898486 * k7_0 + -0.020331201708508627 * k8_0)
    y1 = z1 + h * (0.0 + 0.47766253643826434 * k0_1 + -2.4881146199716677 * k3_1 + -0.590290826836843 * k4_1 + 21.230051448181193 * k5_1 + 15.279233632882423 * k6_1 + -33.28821096898486 * k7_1 + -0.020331201708508627 * k8_1)
    y2 = z2 + h * (0.0 + 0.47766253643826434 * k0_2 + -2.4881146199716677 * k3_2 + -0.590290826836843 * k4_2 + 21.230051448181193 * k5_2 + 15.279233632882423 * k6_2 + -33.28821096898486 * k7_2 + -0.020331201708508627 * k8_2)
    y3 = z3 + h * (0.0 + 0.47766253643826434 * k0_3 + -2.4881146199716677 * k3_3 + -0.590290826836843 * k4_3 + 21.230051448181193 * k5_3 + 15.279233632882423 * k6_3 + -33.28821096898486 * k7_3 + -0.020331201708508627 * k8_3)
    y4 = z4 + h * (0.0 + 0.47766253643826434 * k0_4 + -2.4881146199716677 * k3_4 + -0.590290826836843 * k4_4 + 21.230051448181193 * k5_4 + 15.279233632882423 * k6_4 + -33.28821096898486 * k7_4 + -0.020331201708508627 * k8_4)
    k9_0, k9_1, k9_2, k9_3, k9_4 = _rhs_s(t + 0.6 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[9, 0] = k9_0
    K[9, 1] = k9_1
    K[9, 2] = k9_2
    K[9, 3] = k9_3
    K[9, 4] = k9_4
    y0 = z0 + h * (0.0 + -0.9371424300859873 * k0_0 + 5.186372428844064 * k3_0 + 1.0914373489967295 * k4_0 + -8.149787010746927 * k5_0 + -18.52006565999696 * k6_0 + 22.739487099350505 * k7_0 + 2.4936055526796523 * k8_0 + -3.0467644718982196 * k9_0)
    y1 = z1 + h * (0.0 + -0.9371424300859873 * k0_1 + 5.186372428844064 * k3_1 + 1.0914373489967295 * k4_1 + -8.149787010746927 * k5_1 + -18.52006565999696 * k6_1 + 22.739487099350505 * k7_1 + 2.4936055526796523 * k8_1 + -3.0467644718982196 * k9_1)
    y2 = z2 + h * (0.0 + -0.9371424300859873 * k0_2 + 5.186372428844064 * k3_2 + 1.0914373489967295 * k4_2 + -8.149787010746927 * k5_2 + -18.52006565999696 * k6_2 + 22.739487099350505 * k7_2 + 2.4936055526796523 * k8_2 + -3.0467644718982196 * k9_2)
    y3 = z3 + h * (0.0 + -0.9371424300859873 * k0_3 + 5.186372428844064 * k3_3 + 1.0914373489967295 * k4_3 + -8.149787010746927 * k5_3 + -18.52006565999696 * k6_3 + 22.739487099350505 * k7_3 + 2.4936055526796523 * k8_3 + -3.0467644718982196 * k9_3)
    y4 = z4 + h * (0.0 + -0.9371424300859873 * k0_4 + 5.186372428844064 * k3_4 + 1.0914373489967295 * k4_4 + -8.149787010746927 * k5_4 + -18.52006565999696 * k6_4 + 22.739487099350505 * k7_4 + 2.4936055526796523 * k8_4 + -3.0467644718982196 * k9_4)
    k10_0, k10_1, k10_2, k10_3, k10_4 = _rhs_s(t + 0.8571428571428571 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[10, 0] = k10_0
    K[10, 1] = k10_1
    K[10, 2] = k10_2
    K[10, 3] = k10_3
    K[10, 4] = k10_4
    y0 = z0 + h * (0.0 + 2.273310147516538 * k0_0 + -10.53449546673725 * k3_0 + -2.0008720582248625 * k4_0 + -17.9589318631188 * k5_0 + 27.94888452941996 * k6_0 + -2.8589982771350235 * k7_0 + -8.87285693353063 * k8_0 + 12.360567175794303 * k9_0 + 0.6433927460157636 * k10_0)
    y1 = z1 + h * (0.0 + 2.273310147516538 * k0_1 + -10.53449546673725 * k3_1 + -2.0008720582248625 * k4_1 + -17.9589318631188 * k5_1 + 27.94888452941996 * k6_1 + -2.8589982771350235 * k7_1 + -8.87285693353063 * k8_1 + 12.360567175794303 * k9_1 + 0.6433927460157636 * k10_1)
    y2 = z2 + h * (0.0 + 2.273310147516538 * k0_2 + -10.53449546673725 * k3_2 + -2.0008720582248625 * k4_2 + -17.9589318631188 * k5_2 + 27.94888452941996 * k6_2 + -2.8589982771350235 * k7_2 + -8.87285693353063 * k8_2 + 12.360567175794303 * k9_2 + 0.6433927460157636 * k10_2)
    y3 = z3 + h * (0.0 + 2.273310147516538 * k0_3 + -10.53449546673725 * k3_3 + -2.0008720582248625 * k4_3 + -17.9589318631188 * k5_3 + 27.94888452941996 * k6_3 + -2.8589982771350235 * k7_3 + -8.87285693353063 * k8_3 + 12.360567175794303 * k9_3 + 0.6433927460157636 * k10_3)
    y4 = z4 + h * (0.0 + 2.273310147516538 * k0_4 + -10.53449546673725 * k3_4 + -2.0008720582248625 * k4_4 + -17.9589318631188 * k5_4 + 27.94888452941996 * k6_4 + -2.8589982771350235 * k7_4 + -8.87285693353063 * k8_4 + 12.360567175794303 * k9_4 + 0.6433927460157636 * k10_4)
    k11_0, k11_1, k11_2, k11_3, k11_4 = _rhs_s(t + 1.0 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[11, 0] = k11_0
    K[11, 1] = k11_1
    K[11, 2] = k11_2
    K[11, 3] = k11_3
    K[11, 4] = k11_4
    n0 = z0 + h * (0.0 + 0.054293734116568765 * k0_0 + 4.450312892752409 * k5_0 + 1.8915178993145003 * k6_0 + -5.801203960010585 * k7_0 + 0.3111643669578199 * k8_0 + -0.1521609496625161 * k9_0 + 0.20136540080403034 * k10_0 + 0.04471061572777259 * k11_0)
    znew[0] = n0
    n1 = z1 + h * (0.0 + 0.054293734116568765 * k0_1 + 4.450312892752409 * k5_1 + 1.8915178993145003 * k6_1 + -5.801203960010585 * k7_1 + 0.3111643669578199 * k8_1 + -0.1521609496625161 * k9_1 + 0.20136540080403034 * k10_1 + 0.04471061572777259 * k11_1)
    znew[1] = n1
    n2 = z2 + h * (0.0 + 0.054293734116568765 * k0_2 + 4.450312892752409 * k5_2 + 1.8915178993145003 * k6_2 + -5.801203960010585 * k7_2 + 0.3111643669578199 * k8_2 + -0.1521609496625161 * k9_2 + 0.20136540080403034 * k10_2 + 0.04471061572777259 * k11_2)
    znew[2] = n2
    n3 = z3 + h * (0.0 + 0.054293734116568765 * k0_3 + 4.450312892752409 * k5_3 + 1.8915178993145003 * k6_3 + -5.801203960010585 * k7_3 + 0.3111643669578199 * k8_3 + -0.1521609496625161 * k9_3 + 0.20136540080403034 * k10_3 + 0.04471061572777259 * k11_3)
    znew[3] = n3
    n4 = z4 + h * (0.0 + 0.054293734116568765 * k0_4 + 4.450312892752409 * k5_4 + 1.8915178993145003 * k6_4 + -5.801203960010585 * k7_4 + 0.3111643669578199 * k8_4 + -0.1521609496625161 * k9_4 + 0.20136540080403034 * k10_4 + 0.04471061572777259 * k11_4)
    znew[4] = n4
    k12_0, k12_1, k12_2, k12_3, k12_4 = _rhs_s(t + h, n0, n1, n2, n3, n4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[12, 0] = k12_0
    K[12, 1] = k12_1
    K[12, 2] = k12_2
    K[12, 3] = k12_3
    K[12, 4] = k12_4
    e5 = 0.0
    e3 = 0.0
    sc = atol + rtol * max(abs(z0), abs(n0))
    a5 = (0.0 + 0.01312004499419488 * k0_0 + -1.2251564463762044 * k5_0 + -0.4957589496572502 * k6_0 + 1.6643771824549864 * k7_0 + -0.35032884874997366 * k8_0 + 0.3341791187130175 * k9_0 + 0.08192320648511571 * k10_0 + -0.022355307863886294 * k11_0) / sc
    a3 = (0.0 + -0.18980075407240762 * k0_0 + 4.450312892752409 * k5_0 + 1.8915178993145003 * k6_0 + -5.801203960010585 * k7_0 + -0.4226823213237919 * k8_0 + -0.1521609496625161 * k9_0 + 0.20136540080403034 * k10_0 + 0.02265179219836082 * k11_0) / sc
    e5 += a5 * a5
    e3 += a3 * a3
    sc = atol + rtol * max(abs(z1), abs(n1))
    a5 = (0.0 + 0.01312004499419488 * k0_1 + -1.2251564463762044 * k5_1 + -0.4957589496572502 * k6_1 + 1.6643771824549864 * k7_1 + -0.35032884874997366 * k8_1 + 0.3341791187130175 * k9_1 + 0.08192320648511571 * k10_1 + -0.022355307863886294 * k11_1) / sc
    a3 = (0.0 + -0.18980075407240762 * k0_1 + 4.450312892752409 * k5_1 + 1.8915178993145003 * k6_1 + -5.801203960010585 * k7_1 + -0.4226823213237919 * k8_1 + -0.1521609496625161 * k9_1 + 0.20136540080403034 * k10_1 + 0.02265179219836082 * k11_1) / sc
    e5 += a5 * a5
    e3 += a3 * a3
    sc = atol + rtol * max(abs(z2), abs(n2))
    a5 = (0.0 + 0.01312004499419488 * k0_2 + -1.2251564463762044 * k5_2 + -0.4957589496572502 * k6_2 + 1.6643771824549864 * k7_2 + -0.35032884874997366 * k8_2 + 0.3341791187130175 * k9_2 + 0.08192320648511571 * k10_2 + -0.022355307863886294 * k11_2) / sc
    a3 = (0.0 + -0.18980075407240762 * k0_2 + 4.450312892752409 * k5_2 + 1.8915178993145003 * k6_2 + -5.801203960010585 * k7_2 + -0.4226823213237919 * k8_2 + -0.1521609496625161 * k9_2 + 0.20136540080403034 * k10_2 + 0.02265179219836082 * k11_2) / sc
    e5 += a5 * a5
    e3 += a3 * a3
    sc = atol + rtol * max(abs(z3), abs(n3))
    a5 = (0.0 + 0.01312004499419488 * k0_3 + -1.2251564463762044 * k5_3 + -0.4957589496572502 * k6_3 + 1.6643771824549864 * k7_3 + -0.35032884874997366 * k8_3 + 0.3341791187130175 * k9_3 + 0.08192320648511571 * k10_3 + -0.022355307863886294 * k11_3) / sc
    a3 = (0.0 + -0.18980075407240762 * k0_3 + 4.450312892752409 * k5_3 + 1.8915178993145003 * k6_3 + -5.801203960010585 * k7_3 + -0.4226823213237919 * k8_3 + -0.1521609496625161 * k9_3 + 0.20136540080403034 * k10_3 + 0.02265179219836082 * k11_3) / sc
    e5 += a5 * a5
    e3 += a3 * a3
    sc = atol + rtol * max(abs(z4), abs(n4))
    a5 = (0.0 + 0.01312004499419488 * k0_4 + -1.2251564463762044 * k5_4 + -0.4957589496572502 * k6_4 + 1.6643771824549864 * k7_4 + -0.35032884874997366 * k8_4 + 0.3341791187130175 * k9_4 + 0.08192320648511571 * k10_4 + -0.022355307863886294 * k11_4) / sc
    a3 = (0.0 + -0.18980075407240762 * k0_4 + 4.450312892752409 * k5_4 + 1.8915178993145003 * k6_4 + -5.801203960010585 * k7_4 + -0.4226823213237919 * k8_4 + -0.1521609496625161 * k9_4 + 0.20136540080403034 * k10_4 + 0.02265179219836082 * k11_4) / sc
    e5 += a5 * a5
    e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * 5)


@jit
def _dop853_dense_s(t, z, h, znew, p, t_a, phi_a, lit, t_base, K, F):
    """:func:`_dop853_dense` for :func:`_dop853_step_s`, unrolled (bit-identical)."""
    phi_inf, dphi, nrate = _phi_consts(phi_a, lit, p[I_])
    z0 = z[0]
    z1 = z[1]
    z2 = z[2]
    z3 = z[3]
    z4 = z[4]
    k0_0 = K[0, 0]
    k0_1 = K[0, 1]
    k0_2 = K[0, 2]
    k0_3 = K[0, 3]
    k0_4 = K[0, 4]
    k1_0 = K[1, 0]
    k1_1 = K[1, 1]
    k1_2 = K[1, 2]
    k1_3 = K[1, 3]
    k1_4 = K[1, 4]
    k2_0 = K[2, 0]
    k2_1 = K[2, 1]
    k2_2 = K[2, 2]
    k2_3 = K[2, 3]
    k2_4 = K[2, 4]
    k3_0 = K[3, 0]
    k3_1 = K[3, 1]
    k3_2 = K[3, 2]
    k3_3 = K[3, 3]
    k3_4 = K[3, 4]
    k4_0 = K[4, 0]
    k4_1 = K[4, 1]
    k4_2 = K[4, 2]
    k4_3 = K[4, 3]
    k4_4 = K[4, 4]
    k5_0 = K[5, 0]
    k5_1 = K[5, 1]
    k5_2 = K[5, 2]
    k5_3 = K[5, 3]
    k5_4 = K[5, 4]
    k6_0 = K[6, 0]
    k6_1 = K[6, 1]
    k6_2 = K[6, 2]
    k6_3 = K[6, 3]
    k6_4 = K[6, 4]
    k7_0 = K[7, 0]
    k7_1 = K[7, 1]
    k7_2 = K[7, 2]
    k7_3 = K[7, 3]
    k7_4 = K[7, 4]
    k8_0 = K[8, 0]
    k8_1 = K[8, 1]
    k8_2 = K[8, 2]
    k8_3 = K[8, 3]
    k8_4 = K[8, 4]
    k9_0 = K[9, 0]
    k9_1 = K[9, 1]
    k9_2 = K[9, 2]
    k9_3 = K[9, 3]
    k9_4 = K[9, 4]
    k10_0 = K[10, 0]
    k10_1 = K[10, 1]
    k10_2 = K[10, 2]
    k10_3 = K[10, 3]
    k10_4 = K[10, 4]
    k11_0 = K[11, 0]
    k11_1 = K[11, 1]
    k11_2 = K[11, 2]
    k11_3 = K[11, 3]
    k11_4 = K[11, 4]
    k12_0 = K[12, 0]
    k12_1 = K[12, 1]
    k12_2 = K[12, 2]
    k12_3 = K[12, 3]
    k12_4 = K[12, 4]
    y0 = z0 + h * (0.0 + 0.056167502283047954 * k0_0 + 0.25350021021662483 * k6_0 + -0.2462390374708025 * k7_0 + -0.12419142326381637 * k8_0 + 0.15329179827876568 * k9_0 + 0.00820105229563469 * k10_0 + 0.007567897660545699 * k11_0 + -0.008298 * k12_0)
    y1 = z1 + h * (0.0 + 0.056167502283047954 * k0_1 + 0.25350021021662483 * k6_1 + -0.2462390374708025 * k7_1 + -0.12419142326381637 * k8_1 + 0.15329179827876568 * k9_1 + 0.00820105229563469 * k10_1 + 0.007567897660545699 * k11_1 + -0.008298 * k12_1)
    y2 = z2 + h * (0.0 + 0.056167502283047954 * k0_2 + 0.25350021021662483 * k6_2 + -0.2462390374708025 * k7_2 + -0.12419142326381637 * k8_2 + 0.15329179827876568 * k9_2 + 0.00820105229563469 * k10_2 + 0.007567897660545699 * k11_2 + -0.008298 * k12_2)
    y3 = z3 + h * (0.0 + 0.056167502283047954 * k0_3 + 0.25350021021662483 * k6_3 + -0.2462390374708025 * k7_3 + -0.12419142326381637 * k8_3 + 0.15329179827876568 * k9_3 + 0.00820105229563469 * k10_3 + 0.007567897660545699 * k11_3 + -0.008298 * k12_3)
    y4 = z4 + h * (0.0 + 0.056167502283047954 * k0_4 + 0.25350021021662483 * k6_4 + -0.2462390374708025 * k7_4 + -0.12419142326381637 * k8_4 + 0.15329179827876568 * k9_4 + 0.00820105229563469 * k10_4 + 0.007567897660545699 * k11_4 + -0.008298 * k12_4)
    k13_0, k13_1, k13_2, k13_3, k13_4 = _rhs_s(t + 0.1 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[13, 0] = k13_0
    K[13, 1] = k13_1
    K[13, 2] = k13_2
    K[13, 3] = k13_3
    K[13, 4] = k13_4
    y0 = z0 + h * (0.0 + 0.03183464816350214 * k0_0 + 0.028300909672366776 * k5_0 + 0.053541988307438566 * k6_0 + -0.05492374857139099 * k7_0 + -0.00010834732869724932 * k10_0 + 0.0003825710908356584 * k11_0 + -0.00034046500868740456 * k12_0 + 0.1413124436746325 * k13_0)
    y1 = z1 + h * (0.0 + 0.03183464816350214 * k0_1 + 0.028300909672366776 * k5_1 + 0.053541988307438566 * k6_1 + -0.05492374857139099 * k7_1 + -0.00010834732869724932 * k10_1 + 0.0003825710908356584 * k11_1 + -0.00034046500868740456 * k12_1 + 0.1413124436746325 * k13_1)
    y2 = z2 + h * (0.0 + 0.03183464816350214 * k0_2 + 0.028300909672366776 * k5_2 + 0.053541988307438566 * k6_2 + -0.05492374857139099 * k7_2 + -0.00010834732869724932 * k10_2 + 0.0003825710908356584 * k11_2 + -0.00034046500868740456 * k12_2 + 0.1413124436746325 * k13_2)
    y3 = z3 + h * (0.0 + 0.03183464816350214 * k0_3 + 0.028300909672366776 * k5_3 + 0.053541988307438566 * k6_3 + -0.05492374857139099 * k7_3 + -0.00010834732869724932 * k10_3 + 0.0003825710908356584 * k11_3 + -0.00034046500868740456 * k12_3 + 0.1413124436746325 * k13_3)
    y4 = z4 + h * (0.0 + 0.03183464816350214 * k0_4 + 0.028300909672366776 * k5_4 + 0.053541988307438566 * k6_4 + -0.05492374857139099 * k7_4 + -0.00010834732869724932 * k10_4 + 0.0003825710908356584 * k11_4 + -0.00034046500868740456 * k12_4 + 0.1413124436746325 * k13_4)
    k14_0, k14_1, k14_2, k14_3, k14_4 = _rhs_s(t + 0.2 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[14, 0] = k14_0
    K[14, 1] = k14_1
    K[14, 2] = k14_2
    K[14, 3] = k14_3
    K[14, 4] = k14_4
    y0 = z0 + h * (0.0 + -0.42889630158379194 * k0_0 + -4.697621415361164 * k5_0 + 7.683421196062599 * k6_0 + 4.06898981839711 * k7_0 + 0.3567271874552811 * k8_0 + -0.0013990241651590145 * k12_0 + 2.9475147891527724 * k13_0 + -9.15095847217987 * k14_0)
    y1 = z1 + h * (0.0 + -0.42889630158379194 * k0_1 + -4.697621415361164 * k5_1 + 7.683421196062599 * k6_1 + 4.06898981839711 * k7_1 + 0.3567271874552811 * k8_1 + -0.0013990241651590145 * k12_1 + 2.9475147891527724 * k13_1 + -9.15095847217987 * k14_1)
    y2 = z2 + h * (0.0 + -0.42889630158379194 * k0_2 + -4.697621415361164 * k5_2 + 7.683421196062599 * k6_2 + 4.06898981839711 * k7_2 + 0.3567271874552811 * k8_2 + -0.0013990241651590145 * k12_2 + 2.9475147891527724 * k13_2 + -9.15095847217987 * k14_2)
    y3 = z3 + h * (0.0 + -0.42889630158379194 * k0_3 + -4.697621415361164 * k5_3 + 7.683421196062599 * k6_3 + 4.06898981839711 * k7_3 + 0.3567271874552811 * k8_3 + -0.0013990241651590145 * k12_3 + 2.9475147891527724 * k13_3 + -9.15095847217987 * k14_3)
    y4 = z4 + h * (0.0 + -0.42889630158379194 * k0_4 + -4.697621415361164 * k5_4 + 7.683421196062599 * k6_4 + 4.06898981839711 * k7_4 + 0.3567271874552811 * k8_4 + -0.0013990241651590145 * k12_4 + 2.9475147891527724 * k13_4 + -9.15095847217987 * k14_4)
    k15_0, k15_1, k15_2, k15_3, k15_4 = _rhs_s(t + 0.7777777777777778 * h, y0, y1, y2, y3, y4, p, t_a, lit, t_base, phi_inf, dphi, nrate, phi_a)
    K[15, 0] = k15_0
    K[15, 1] = k15_1
    K[15, 2] = k15_2
    K[15, 3] = k15_3
    K[15, 4] = k15_4
    dz = znew[0] - z0
    F[0, 0] = dz
    F[1, 0] = h * k0_0 - dz
    F[2, 0] = 2.0 * dz - h * (k12_0 + k0_0)
    F[3, 0] = h * (0.0 + -8.428938276109013 * k0_0 + 0.5667149535193777 * k5_0 + -3.0689499459498917 * k6_0 + 2.38466765651207 * k7_0 + 2.117034582445028 * k8_0 + -0.871391583777973 * k9_0 + 2.2404374302607883 * k10_0 + 0.6315787787694688 * k11_0 + -0.08899033645133331 * k12_0 + 18.148505520854727 * k13_0 + -9.194632392478356 * k14_0 + -4.436036387594894 * k15_0)
    F[4, 0] = h * (0.0 + 10.427508642579134 * k0_0 + 242.28349177525817 * k5_0 + 165.20045171727028 * k6_0 + -374.5467547226902 * k7_0 + -22.113666853125306 * k8_0 + 7.733432668472264 * k9_0 + -30.674084731089398 * k10_0 + -9.332130526430229 * k11_0 + 15.697238121770845 * k12_0 + -31.139403219565178 * k13_0 + -9.35292435884448 * k14_0 + 35.81684148639408 * k15_0)
    F[5, 0] = h * (0.0 + 19.985053242002433 * k0_0 + -387.0373087493518 * k5_0 + -189.17813819516758 * k6_0 + 527.8081592054236 * k7_0 + -11.57390253995963 * k8_0 + 6.8812326946963 * k9_0 + -1.0006050966910838 * k10_0 + 0.7777137798053443 * k11_0 + -2.778205752353508 * k12_0 + -60.19669523126412 * k13_0 + 84.32040550667716 * k14_0 + 11.99229113618279 * k15_0)
    F[6, 0] = h * (0.0 + -25.69393346270375 * k0_0 + -154.18974869023643 * k5_0 + -231.5293791760455 * k6_0 + 357.6391179106141 * k7_0 + 93.40532418362432 * k8_0 + -37.45832313645163 * k9_0 + 104.0996495089623 * k10_0 + 29.8402934266605 * k11_0 + -43.53345659001114 * k12_0 + 96.32455395918828 * k13_0 + -39.17726167561544 * k14_0 + -149.72683625798564 * k15_0)
    dz = znew[1] - z1
    F[0, 1] = dz
    F[1, 1] = h * k0_1 - dz
    F[2, 1] = 2.0 * dz - h * (k12_1 + k0_1)
    F[3, 1] = h * (0.0 + -8.428938276109013 * k0_1 + 0.5667149535193777 * k5_1 + -3.0689499459498917 * k6_1 + 2.38466765651207 * k7_1 + 2.117034582445028 * k8_1 + -0.871391583777973 * k9_1 + 2.2404374302607883 * k10_1 + 0.6315787787694688 * k11_1 + -0.08899033645133331 * k12_1 + 18.148505520854727 * k13_1 + -9.194632392478356 * k14_1 + -4.436036387594894 * k15_1)
    F[4, 1] = h * (0.0 + 10.427508642579134 * k0_1 + 242.28349177525817 * k5_1 + 165.20045171727028 * k6_1 + -374.5467547226902 * k7_1 + -22.113666853125306 * k8_1 + 7.733432668472264 * k9_1 + -30.674084731089398 * k10_1 + -9.332130526430229 * k11_1 + 15.697238121770845 * k12_1 + -31.139403219565178 * k13_1 + -9.35292435884448 * k14_1 + 35.81684148639408 * k15_1)
    F[5, 1] = h * (0.0 + 19.985053242002433 * k0_1 + -387.0373087493518 * k5_1 + -189.17813819516758 * k6_1 + 527.8081592054236 * k7_1 + -11.57390253995963 * k8_1 + 6.8812326946963 * k9_1 + -1.0006050966910838 * k10_1 + 0.7777137798053443 * k11_1 + -2.778205752353508 * k12_1 + -60.19669523126412 * k13_1 + 84.32040550667716 * k14_1 + 11.99229113618279 * k15_1)
    F[6, 1] = h * (0.0 + -25.69393346270375 * k0_1 + -154.18974869023643 * k5_1 + -231.5293791760455 * k6_1 + 357.6391179106141 * k7_1 + 93.40532418362432 * k8_1 + -37.45832313645163 * k9_1 + 104.0996495089623 * k10_1 + 29.8402934266605 * k11_1 + -43.53345659001114 * k12_1 + 96.32455395918828 * k13_1 + -39.17726167561544 * k14_1 + -149.72683625798564 * k15_1)
    dz = znew[2] - z2
    F[0, 2] = dz
    F[1, 2] = h * k0_2 - dz
    F[2, 2] = 2.0 * dz - h * (k12_2 + k0_2)
    F[3, 2] = h * (0.0 + -8.428938276109013 * k0_2 + 0.5667149535193777 * k5_2 + -3.0689499459498917 * k6_2 + 2.38466765651207 * k7_2 + 2.117034582445028 * k8_2 + -0.871391583777973 * k9_2 + 2.2404374302607883 * k10_2 + 0.6315787787694688 * k11_2 + -0.08899033645133331 * k12_2 + 18.148505520854727 * k13_2 + -9.194632392478356 * k14_2 + -4.436036387594894 * k15_2)
    F[4, 2] = h * (0.0 + 10.427508642579134 * k0_2 + 242.28349177525817 * k5_2 + 165.20045171727028 * k6_2 + -374.5467547226902 * k7_2 + -22.113666853125306 * k8_2 + 7.733432668472264 * k9_2 + -30.674084731089398 * k10_2 + -9.332130526430229 * k11_2 + 15.697238121770845 * k12_2 + -31.139403219565178 * k13_2 + -9.35292435884448 * k14_2 + 35.81684148639408 * k15_2)
    F[5, 2] = h * (0.0 + 19.985053242002433 * k0_2 + -387.0373087493518 * k5_2 + -189.17813819516758 * k6_2 + 527.8081592054236 * k7_2 + -11.57390253995963 * k8_2 + 6.8812326946963 * k9_2 + -1.0006050966910838 * k10_2 + 0.7777137798053443 * k11_2 + -2.778205752353508 * k12_2 + -60.19669523126412 * k13_2 + 84.32040550667716 * k14_2 + 11.99229113618279 * k15_2)
    F[6, 2] = h * (0.0 + -25.69393346270375 * k0_2 + -154.18974869023643 * k5_2 + -231.5293791760455 * k6_2 + 357.6391179106141 * k7_2 + 93.40532418362432 * k8_2 + -37.45832313645163 * k9_2 + 104.0996495089623 * k10_2 + 29.8402934266605 * k11_2 + -43.53345659001114 * k12_2 + 96.32455395918828 * k13_2 + -39.17726167561544 * k14_2 + -149.72683625798564 * k15_2)
    dz = znew[3] - z3
    F[0, 3] = dz
    F[1, 3] = h * k0_3 - dz
    F[2, 3] = 2.0 * dz - h * (k12_3 + k0_3)
    F[3, 3] = h * (0.0 + -8.428938276109013 * k0_3 + 0.5667149535193777 * k5_3 + -3.0689499459498917 * k6_3 + 2.38466765651207 * k7_3 + 2.117034582445028 * k8_3 + -0.871391583777973 * k9_3 + 2.2404374302607883 * k10_3 + 0.6315787787694688 * k11_3 + -0.08899033645133331 * k12_3 + 18.148505520854727 * k13_3 + -9.194632392478356 * k14_3 + -4.436036387594894 * k15_3)
    F[4, 3] = h * (0.0 + 10.427508642579134 * k0_3 + 242.28349177525817 * k5_3 + 165.20045171727028 * k6_3 + -374.5467547226902 * k7_3 + -22.113666853125306 * k8_3 + 7.733432668472264 * k9_3 + -30.674084731089398 * k10_3 + -9.332130526430229 * k11_3 + 15.697238121770845 * k12_3 + -31.139403219565178 * k13_3 + -9.35292435884448 * k14_3 + 35.81684148639408 * k15_3)
    F[5, 3] = h * (0.0 + 19.985053242002433 * k0_3 + -387.0373087493518 * k5_3 + -189.17813819516758 * k6_3 + 527.8081592054236 * k7_3 + -11.57390253995963 * k8_3 + 6.8812326946963 * k9_3 + -1.0006050966910838 * k10_3 + 0.7777137798053443 * k11_3 + -2.778205752353508 * k12_3 + -60.19669523126412 * k13_3 + 84.32040550667716 * k14_3 + 11.99229113618279 * k15_3)
    F[6, 3] = h * (0.0 + -25.69393346270375 * k0_3 + -154.18974869023643 * k5_3 + -231.5293791760455 * k6_3 + 357.6391179106141 * k7_3 + 93.40532418362432 * k8_3 + -37.45832313645163 * k9_3 + 104.0996495089623 * k10_3 + 29.8402934266605 * k11_3 + -43.53345659001114 * k12_3 + 96.32455395918828 * k13_3 + -39.17726167561544 * k14_3 + -149.72683625798564 * k15_3)
    dz = znew[4] - z4
    F[0, 4] = dz
    F[1, 4] = h * k0_4 - dz
    F[2, 4] = 2.0 * dz - h * (k12_4 + k0_4)
    F[3, 4] = h * (0.0 + -8.428938276109013 * k0_4 + 0.5667149535193777 * k5_4 + -3.0689499459498917 * k6_4 + 2.38466765651207 * k7_4 + 2.117034582445028 * k8_4 + -0.871391583777973 * k9_4 + 2.2404374302607883 * k10_4 + 0.6315787787694688 * k11_4 + -0.08899033645133331 * k12_4 + 18.148505520854727 * k13_4 + -9.194632392478356 * k14_4 + -4.436036387594894 * k15_4)
    F[4, 4] = h * (0.0 + 10.427508642579134 * k0_4 + 242.28349177525817 * k5_4 + 165.20045171727028 * k6_4 + -374.5467547226902 * k7_4 + -22.113666853125306 * k8_4 + 7.733432668472264 * k9_4 + -30.674084731089398 * k10_4 + -9.332130526430229 * k11_4 + 15.697238121770845 * k12_4 + -31.139403219565178 * k13_4 + -9.35292435884448 * k14_4 + 35.81684148639408 * k15_4)
    F[5, 4] = h * (0.0 + 19.985053242002433 * k0_4 + -387.0373087493518 * k5_4 + -189.17813819516758 * k6_4 + 527.8081592054236 * k7_4 + -11.57390253995963 * k8_4 + 6.8812326946963 * k9_4 + -1.0006050966910838 * k10_4 + 0.7777137798053443 * k11_4 + -2.778205752353508 * k12_4 + -60.19669523126412 * k13_4 + 84.32040550667716 * k14_4 + 11.99229113618279 * k15_4)
    F[6, 4] = h * (0.0 + -25.69393346270375 * k0_4 + -154.18974869023643 * k5_4 + -231.5293791760455 * k6_4 + 357.6391179106141 * k7_4 + 93.40532418362432 * k8_4 + -37.45832313645163 * k9_4 + 104.0996495089623 * k10_4 + 29.8402934266605 * k11_4 + -43.53345659001114 * k12_4 + 96.32455395918828 * k13_4 + -39.17726167561544 * k14_4 + -149.72683625798564 * k15_4)
# END GENERATED by tools/gen_dop853.py


@jit
def _dense(z, F, i, x):
    """Component ``i`` of the dense output at fraction ``x`` of the step."""
    omx = 1.0 - x
    v = F[6, i] * x
    v = (v + F[5, i]) * omx
    v = (v + F[4, i]) * x
    v = (v + F[3, i]) * omx
    v = (v + F[2, i]) * x
    v = (v + F[1, i]) * omx
    v = (v + F[0, i]) * x
    return z[i] + v


@jit
def _gfun(which, z, F, x, R_p):
    """Event functions on the dense output: 0 -> r - R_p (switch), 1 -> y - r (contact gap),
    2 -> ydot, 3 -> rdot."""
    if which == 0:
        return _dense(z, F, 2, x) - R_p
    if which == 1:
        return _dense(z, F, 0, x) - _dense(z, F, 2, x)
    if which == 2:
        return _dense(z, F, 1, x)
    return _dense(z, F, 3, x)


@jit
def _root(which, z, F, R_p, xa, ga, xb, gb):
    """Root of an event function on [xa, xb] (signs of ga, gb differ): Illinois regula falsi."""
    side = 0
    for _ in range(100):
        x = (xa * gb - xb * ga) / (gb - ga)
        if not (xa < x < xb):
            x = 0.5 * (xa + xb)
        gx = _gfun(which, z, F, x, R_p)
        if gx == 0.0 or (xb - xa) < 4e-16:
            return x
        if (gx > 0.0) == (gb > 0.0):
            xb, gb = x, gx
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            xa, ga = x, gx
            if side == 1:
                gb *= 0.5
            side = 1
    return 0.5 * (xa + xb)


_N_SAMPLES = 4  # sub-intervals per step scanned for the mode events (catches grazing pairs)


@jit
def _first_exit(which, z, F, R_p, exit_positive):
    """Earliest x in (0, 1] where event function ``which`` reaches its exit side, or -1.0.

    The value at x = 0 is not trusted (right after an event it sits on the boundary, on either
    side by rounding); interior samples make a touch-and-go pair inside one step visible.
    """
    xp = 0.0
    gp = 0.0
    for j in range(1, _N_SAMPLES + 1):
        x = j / _N_SAMPLES
        gx = _gfun(which, z, F, x, R_p)
        out = gx > 0.0 if exit_positive else gx <= 0.0
        if out:
            if j == 1:
                g0 = _gfun(which, z, F, 0.0, R_p)
                inside0 = (g0 <= 0.0) if exit_positive else (g0 > 0.0)
                xp, gp = 0.0, g0
                if not inside0:
                    # On the exit side at the start: a rounding remnant of the event that just
                    # happened (the function goes inside, then comes back), or a real
                    # inconsistency. Look closer to the start for an inside point.
                    xi = x
                    found = False
                    for _ in range(40):
                        xi *= 0.25
                        gi = _gfun(which, z, F, xi, R_p)
                        if (gi <= 0.0) if exit_positive else (gi > 0.0):
                            found = True
                            break
                    if not found:
                        return 0.0  # across from the start: change mode now
                    xp, gp = xi, gi
            if gx == 0.0:
                return x
            return _root(which, z, F, R_p, xp, gp, x, gx)
        xp, gp = x, gx
    return -1.0


@jit
def _maybe_exits(g0, g1, m0, m1, exit_positive):
    """Whether an event function may reach its exit side within a step, judged cheaply.

    ``g0, g1`` are its values at the ends of the step and ``m0, m1`` its derivatives times the
    step. The cubic Hermite interpolant is checked at the scan points with a safety margin of
    half the function's variation over the step: a well-resolved step is far closer to a cubic
    than that, so only steps that come near the boundary pay for the dense output.
    """
    margin = 0.5 * max(abs(m0), abs(m1), abs(g1 - g0))
    for j in range(1, _N_SAMPLES + 1):
        x = j / _N_SAMPLES
        x2 = x * x
        x3 = x2 * x
        hx = ((2.0 * x3 - 3.0 * x2 + 1.0) * g0 + (x3 - 2.0 * x2 + x) * m0
              + (-2.0 * x3 + 3.0 * x2) * g1 + (x3 - x2) * m1)
        if exit_positive:
            if hx > -margin:
                return True
        elif hx <= margin:
            return True
    return False


@jit
def _x_rmax(z, F, R_p, x_end):
    """Fraction of the step at which rdot crosses zero downwards within (0, x_end], or -1.0."""
    if z[3] > _RDOT_EPS:
        g_end = _dense(z, F, 3, x_end)
        if g_end <= 0.0:
            return _root(3, z, F, R_p, 0.0, z[3], x_end, g_end)
    return -1.0


@jit
def _x_apex(z, F, h, x_end, g, beta, contact):
    """Fraction of the step at the apex of a free flight within (0, x_end], or -1.0."""
    if not contact and z[1] > 0.0 and _dense(z, F, 1, x_end) <= 0.0:
        tau, _ = flight_apex(z[0], z[1], g, beta)
        return min(tau / h, x_end)
    return -1.0


# The event integrator's two large kernels, _event_core and _sigma_phase, take flat arguments:
# each is a unit (_Unit), compiled once for one signature and called through its address.


@jit
def _emit_records(ev, n_ev, t, h, x_end, z, F, p, t_a, phi_a, lit, contact, record_from,
                  record_mask, t_fresh, apex_at_end):
    """Record apexes (exact free flight) and radius maxima within (0, x_end] of the step.

    Those before ``t_fresh`` are the one a previous call stopped at (its residual ydot or rdot
    may still be +0): they were recorded then, and are skipped now. ``apex_at_end``: the step
    was cut at the apex the run stops at (``x_end`` is that apex), which is recorded even where
    the dense output's ydot at ``x_end`` is still +0.

    Positional, unlike the kernels around it: it runs on every step with a dense output, and a
    named tuple holding an array costs a reference count on each call.
    """
    g = p[G_]
    beta = p[BETA_]
    I = p[I_]
    R_p = p[R_P_]
    x_a = _x_apex(z, F, h, x_end, g, beta, contact) if record_mask & (1 << APEX) else -1.0
    if apex_at_end and record_mask & (1 << APEX):
        x_a = x_end
    x_r = _x_rmax(z, F, R_p, x_end) if record_mask & (1 << R_MAX) else -1.0
    if x_a >= 0.0 and t + x_a * h < t_fresh:
        x_a = -1.0
    if x_r >= 0.0 and t + x_r * h < t_fresh:
        x_r = -1.0
    for pass_ in range(2):
        # the two records in time order
        first_apex = x_a >= 0.0 and (x_r < 0.0 or x_a <= x_r)
        if (pass_ == 0) == first_apex and x_a >= 0.0 and t + x_a * h >= record_from:
            _, y_apex = flight_apex(z[0], z[1], g, beta)
            ta = t + x_a * h
            n_ev = _put_event(ev, n_ev, APEX, ta, y_apex, 0.0, _dense(z, F, 2, x_a),
                              _dense(z, F, 3, x_a), phi_exact(ta - t_a, phi_a, lit, I))
        elif (pass_ == 0) != first_apex and x_r >= 0.0 and t + x_r * h >= record_from:
            tr = t + x_r * h
            n_ev = _put_event(ev, n_ev, R_MAX, tr, _dense(z, F, 0, x_r), _dense(z, F, 1, x_r),
                              _dense(z, F, 2, x_r), 0.0, phi_exact(tr - t_a, phi_a, lit, I))
    return n_ev


_SIG_FAIL = -1.0


@jit
def _sigma_phase(z, t, sig0, sig1, t_limit, p, t_a, phi_a, lit, rtol, atol, out, out_t0, dt_out,
                 n_out, out_k, ev, record_from, record_mask, n_ev, forbid_rmax, W):
    """Integrate a contact boundary layer with ``sigma = sqrt(r - y)`` as the variable.

    From ``sigma = sig0`` to ``sig1`` (up or down), ``z = (y, ydot, r, rdot)`` at time ``t``.
    In sigma the Hertz force is a cube and the solution analytic, so a few large steps cross the
    layer where time steps are throttled by the force's singular derivative at ``d = 0``. The
    phase fails (returns ``tau = -1``, ``z`` untouched) if ``d'`` changes sign, the light
    switches, the phase would pass ``t_limit``, or (with ``forbid_rmax``) a maximum of r falls
    inside it: the caller then steps in time as usual.

    The light piece is ``p`` (the parameters), the anchor ``(t_a, phi_a)`` of phi's closed form
    and the flag ``lit``; the output grid is ``out_t0 + k dt_out`` into ``out`` (``n_out`` rows
    filled, next sample ``out_k``), the events go to ``ev`` (``n_ev`` rows filled; those before
    ``record_from`` or not in ``record_mask`` not stored), as in :func:`event_integrate`; ``W``
    is the integrator's scratch space (:func:`work_space`). A unit (:data:`_SIGMA_PHASE`).
    Returns ``(tau, n_out, n_ev, out_k, n_steps)``; on success ``z`` is advanced by ``tau``.
    """
    K = W[W_K:W_K + 16]
    F = W[W_F:W_F + 7]
    znew = W[W_ZNEW]
    R_p = p[R_P_]
    I = p[I_]
    n_ev0 = n_ev
    n_out0 = n_out
    out_k0 = out_k
    direction = 1.0 if sig1 > sig0 else -1.0
    w = np.empty(5)
    for i in range(4):
        w[i] = z[i]
    w[4] = 0.0
    dsign = 1.0 if (w[3] - w[1]) > 0.0 else -1.0
    x = sig0
    h = (sig1 - sig0) / 3.0
    _f4(x, w, p, t_a, phi_a, lit, True, True, t, K, 0)
    n_steps = 0
    done = False
    while not done:
        if n_steps > 60:
            return _SIG_FAIL, n_out0, n_ev0, out_k0, n_steps
        hs = h
        last = False
        if (x + hs - sig1) * direction >= 0.0:
            hs = sig1 - x
            last = True
        err = _dop853_step_s(x, w, hs, p, t_a, phi_a, lit, t, K, znew, rtol, atol)
        n_steps += 1
        if not math.isfinite(err) or err > 1.0:
            fac = 0.2 if not math.isfinite(err) else max(0.2, 0.9 * err ** -0.125)
            h = hs * fac
            continue
        if ((znew[3] - znew[1]) * dsign <= 0.0 or (znew[2] > R_p) != lit
                or t + znew[4] > t_limit or znew[4] < w[4]):
            return _SIG_FAIL, n_out0, n_ev0, out_k0, n_steps
        t_step_end = t + znew[4]
        need_out = dt_out > 0.0 and out_t0 + out_k * dt_out <= t_step_end
        rmax = w[3] > _RDOT_EPS and znew[3] <= 0.0
        if rmax and forbid_rmax:
            return _SIG_FAIL, n_out0, n_ev0, out_k0, n_steps
        if need_out or rmax:
            _dop853_dense_s(x, w, hs, znew, p, t_a, phi_a, lit, t, K, F)
            while dt_out > 0.0 and out_t0 + out_k * dt_out <= t_step_end:
                if n_out >= out.shape[0]:
                    return _SIG_FAIL, n_out0, n_ev0, out_k0, n_steps
                t_o = out_t0 + out_k * dt_out
                # the sample's sigma: bisect tau(x) = t_o - t on the step (tau is monotone)
                lo = 0.0
                hi = 1.0
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    if _dense(w, F, 4, mid) < t_o - t:
                        lo = mid
                    else:
                        hi = mid
                xo = 0.5 * (lo + hi)
                if t_o >= record_from:
                    out[n_out, 0] = t_o
                    for i in range(4):
                        out[n_out, i + 1] = _dense(w, F, i, xo)
                    out[n_out, 5] = phi_exact(t_o - t_a, phi_a, lit, I)
                    out[n_out, 6] = 1.0 if lit else 0.0
                    n_out += 1
                out_k += 1
            if rmax and record_mask & (1 << R_MAX):
                if n_ev >= ev.shape[0]:
                    return _SIG_FAIL, n_out0, n_ev0, out_k0, n_steps
                xr = _root(3, w, F, R_p, 0.0, w[3], 1.0, znew[3])
                tr = t + _dense(w, F, 4, xr)
                if tr >= record_from:
                    n_ev = _put_event(ev, n_ev, R_MAX, tr, _dense(w, F, 0, xr),
                                      _dense(w, F, 1, xr), _dense(w, F, 2, xr), 0.0,
                                      phi_exact(tr - t_a, phi_a, lit, I))
        for i in range(5):
            w[i] = znew[i]
            K[0, i] = K[12, i]
        x = sig1 if last else x + hs
        done = last
        if not last:
            fac = 10.0 if err == 0.0 else min(10.0, max(0.2, 0.9 * err ** -0.125))
            h = hs * fac
    for i in range(4):
        z[i] = w[i]
    return w[4], n_out, n_ev, out_k, n_steps


_F64 = types.float64
_I64 = types.int64
_A1 = types.Array(_F64, 1, "A")
_A2 = types.Array(_F64, 2, "A")
_C2 = types.Array(_F64, 2, "C")
#: :func:`_sigma_phase` as a unit (:class:`_Unit`): compiled once, not again inside
#: :func:`_event_core` at each of its two calls.
_SIGMA_PHASE = _Unit(_sigma_phase, (
    _A1, _F64, _F64, _F64, _F64, _A1, _F64, _F64, types.boolean, _F64, _F64, _A2, _F64, _F64,
    _I64, _I64, _A2, _F64, _I64, _I64, types.boolean, _C2))
_sigma_phase_call = _SIGMA_PHASE.call


# Rows of the scratch space of the event integrator (one allocation per call instead of five):
# the stages K, the dense output F, the state, the trial state, a temporary, a memory row for the
# non-resumable runs (never read), and two rows for the env's step kernel
W_K = 0
W_F = 16
W_Z = 23
W_ZNEW = 24
W_TMP = 25
W_MEM = 26
W_OUT = 27
W_PREV = 28
N_W = 29


@jit
def work_space():
    """Scratch space for :func:`_event_core` (``N_W`` rows of ``N_MEM`` columns)."""
    return np.empty((N_W, N_MEM))


@jit
def event_integrate(s, mode, t0, t_end, p, rtol, atol, h0, h_max, out_t0, dt_out, out_k, out, ev,
                    record_from, record_mask, max_steps, stop_kind):
    """Integrate from ``t0`` to ``t_end``, stopping exactly at every mode change.

    DOP853 (8th order, adaptive) integrates ``(y, ydot, r, rdot)``; ``phi`` is never integrated:
    on each light piece it is the exponential of Eqs. 17-19. Every accepted step is scanned on
    its 7th-order dense output for the light switch ``r = R_p`` and the contact change ``y = r``;
    the first one found is located by regula falsi and the step is redone to end exactly there,
    so no step straddles a point where the right-hand side is not smooth. Apex heights come from
    the exact free-flight solution.

    Parameters
    ----------
    s : float64[5], state ``(y, ydot, r, rdot, phi)`` at ``t0``, advanced in place.
    mode : int64[2], ``(lit, contact)`` flags, advanced in place. Set them from the state with
        :func:`initial_mode` at the start of a run and carry them between calls.
    p : float64[11] parameters. rtol, atol : error tolerances of the adaptive step.
    h0 : first step to try (carry the returned ``h_next`` between calls); h_max : largest step.
    out_t0, dt_out, out_k : the output grid is ``out_t0 + k dt_out``; ``out_k`` is the index of
        the next sample to write (``dt_out <= 0``: no output).
    out : output buffer (rows t, y, ydot, r, rdot, phi, lit) from the dense output.
    ev : event buffer (rows kind, t, y, ydot, r, rdot, phi).
    record_from : events and output before this time are not stored.
    record_mask : bit ``k`` set records events of kind ``k`` (:data:`ALL_EVENTS` for all).
    max_steps : budget of attempted steps for this call.
    stop_kind : ``R_MAX`` or ``APEX`` stops right after the first such event (status
        ``STOPPED``); -1 runs to ``t_end``. An event of that kind within 1e-6 of ``t0`` is the
        one a previous call stopped at: it neither stops nor is recorded again.

    Returns
    -------
    (status, t, n_accepted, n_rejected, n_out, n_ev, h_next, out_k)

    Every call starts with a fresh step memory (the flight and contact-onset step proposals,
    the light piece's anchor of phi): a run split into calls takes other steps than one long
    run. :func:`event_integrate_resumable` carries that memory, for runs that must not depend
    on where they are split.
    """
    W = work_space()
    return _event_core_call(s, mode, W[W_MEM], False, t0, t_end, p, h0, out_k, rtol, atol, h_max,
                            max_steps, stop_kind, out, out_t0, dt_out, ev, record_from,
                            record_mask, W)


@jit
def event_integrate_resumable(s, mode, mem, t0, t_end, p, rtol, atol, h0, h_max, out_t0, dt_out,
                              out_k, out, ev, record_from, record_mask, max_steps, stop_kind):
    """:func:`event_integrate` with its step memory carried in ``mem``: exact resumes.

    ``mem`` (float64[:data:`N_MEM`]) holds what :func:`event_integrate` forgets between calls:
    the flight step to restore at take-off, the first step of the last contact, the pending
    onset and aimed-take-off flags, the deepest indentation of the current contact, the anchor
    ``(t_a, phi_a)`` of phi's closed form on the current light piece and the time before which
    a stopped-at event is not recorded again. Start a run with ``mem[MEM_VALID] = 0`` (see
    :func:`fresh_memory`); the call then initialises it from ``s`` and ``t0``, and every call
    leaves it valid for the next. Reset it after changing the state or the parameters.

    Two more differences make the run independent of where it is split:

    * the last step is not shortened to end on ``t_end``: the call stops after the first
      accepted step that reaches ``t_end``, and returns that step's end as ``t`` (>= ``t_end``);
      its events are recorded up to there. ``t_end`` is a request to stop, not a grid point.
    * the contact boundary layers are not cut short at ``t_end``, and a call stops (status
      ``EV_FULL``) while the event buffer still has room for every record a step and its
      boundary layers can write, so the buffer's size never changes a step.

    A run from ``t0`` to ``t2`` and the same run split at any ``t1`` (resumed with the returned
    ``s``, ``mode``, ``mem``, ``t`` and ``h_next``) then take the same steps and give the same
    states and events bit for bit, provided no output grid is requested (``dt_out <= 0``; an
    output buffer's room limits the steps) and the step budget is not spent. The step floor
    that reports ``STEP_UNDERFLOW`` scales with the current ``t``, never with ``t_end``.
    """
    return _event_core_call(s, mode, mem, True, t0, t_end, p, h0, out_k, rtol, atol, h_max,
                            max_steps, stop_kind, out, out_t0, dt_out, ev, record_from,
                            record_mask, work_space())


@jit
def _event_core(s, mode, mem, resumable, t0, t_end, p, h0, out_k, rtol, atol, h_max, max_steps,
                stop_kind, out, out_t0, dt_out, ev, record_from, record_mask, W):
    """The integrator of :func:`event_integrate` (the arguments of those names);
    ``resumable`` selects the variant of :func:`event_integrate_resumable` (``mem`` read and
    written) over the per-call one. ``W`` is the scratch space (:func:`work_space`; its
    contents are not read). Compiled once, on its own (:data:`_EVENT_CORE`), and called through
    :func:`_event_core_call`: flat arguments, as the one signature of a unit is spelt."""
    K = W[W_K:W_K + 16]
    F = W[W_F:W_F + 7]
    z = W[W_Z]
    znew = W[W_ZNEW]
    for i in range(4):
        z[i] = s[i]
    phi_a = s[4]
    t_a = t0
    lit = mode[0] != 0
    contact = mode[1] != 0
    R_p = p[R_P_]
    I = p[I_]
    g = p[G_]
    beta = p[BETA_]
    t = t0
    h = min(h0, h_max)
    h_mem_flight = -1.0  # flight step proposal, restored at take-off
    h_onset = -1.0  # first accepted step of the last contact, tried first at the next onset
    onset_pending = False
    aimed = False
    d_max = 0.0  # deepest indentation seen in the current contact
    want_apex = (record_mask & (1 << APEX)) != 0
    want_rmax = (record_mask & (1 << R_MAX)) != 0
    # an apex or r maximum this close to the start is the one a previous call stopped at
    t_fresh = t0 + 1e-6
    # room kept in the event buffer at the top of each step: enough, when resumable, for every
    # record of the step and of its boundary layers (whose own room checks then always pass)
    ev_room = _EV_ROOM
    t_limit = t_end  # a boundary layer never passes this
    if resumable:
        ev_room = 3 * _EV_ROOM
        t_limit = np.inf
        if mem[MEM_VALID] != 0.0:
            h_mem_flight = mem[MEM_H_FLIGHT]
            h_onset = mem[MEM_H_ONSET]
            onset_pending = mem[MEM_ONSET_PENDING] != 0.0
            aimed = mem[MEM_AIMED] != 0.0
            d_max = mem[MEM_D_MAX]
            t_a = mem[MEM_T_A]
            phi_a = mem[MEM_PHI_A]
            t_fresh = mem[MEM_T_FRESH]
    v_min = 1e-3  # boundary layers in sigma only for transversal contacts (|d'| above this)
    # the sigma layers take few steps, so they are run tighter than the rest: their errors
    # then stay below the time steps' at every tolerance
    sig_rtol = 0.01 * rtol
    sig_atol = 0.01 * atol
    n_acc = 0
    n_rej = 0
    n_out = 0
    n_ev = 0
    n_out_max = out.shape[0]
    n_ev_max = ev.shape[0]
    status = DONE
    _f4(t, z, p, t_a, phi_a, lit, contact, False, 0.0, K, 0)
    while t < t_end:
        if n_acc + n_rej >= max_steps:
            status = MAX_STEPS
            break
        if n_ev + ev_room > n_ev_max:
            status = EV_FULL
            break
        last = False
        hs = h
        if dt_out > 0.0:
            # a step may cover at most as many output samples as the buffer has room for
            room = n_out_max - n_out
            if room < 2:
                status = OUT_FULL
                break
            hs = min(hs, (room - 1) * dt_out)
        if t + hs >= t_end and not resumable:
            hs = t_end - t
            last = True
        err = _dop853_step_t(t, z, hs, p, t_a, phi_a, lit, contact, K, znew, rtol, atol)
        if not math.isfinite(err):
            err = 1e10
        if err > 1.0:
            n_rej += 1
            h = hs * max(0.2, 0.9 * err ** -0.125)
            if contact and not aimed and znew[0] > znew[2]:
                # The step failed because it ran past take-off, where the force's second
                # derivative is singular: aim the next try once at the take-off itself.
                _dop853_dense_t(t, z, hs, znew, p, t_a, phi_a, lit, contact, K, F)
                x_off = _first_exit(1, z, F, R_p, True)
                if 0.0 < x_off < 0.99:
                    h = max(h, x_off * hs)
                    aimed = True
            else:
                aimed = False
            # the floor is ~45 ulps of the current t, not of t_end: a longer horizon must not
            # stop a run that a shorter one integrates
            if h < 1e-14 * max(1.0, abs(t)):
                status = STEP_UNDERFLOW
                break
            continue
        # the step is acceptable: look inside it for mode changes (and the requested stop).
        # The dense output costs three more stages, so it is built only where needed.
        near_sw = _maybe_exits(z[2] - R_p, znew[2] - R_p, hs * z[3], hs * znew[3], not lit)
        near_ct = _maybe_exits(z[0] - z[2], znew[0] - znew[2], hs * (z[1] - z[3]),
                               hs * (znew[1] - znew[3]), contact)
        to_record = ((z[3] > _RDOT_EPS and znew[3] <= 0.0 and (want_rmax or stop_kind == R_MAX))
                     or (not contact and z[1] > 0.0 and znew[1] <= 0.0
                         and (want_apex or stop_kind == APEX)))
        outs = dt_out > 0.0 and out_t0 + out_k * dt_out <= t + hs
        x_ev = 2.0
        which = -1
        dense = near_sw or near_ct or to_record or outs
        if dense:
            _dop853_dense_t(t, z, hs, znew, p, t_a, phi_a, lit, contact, K, F)
            if near_sw:
                x_sw = _first_exit(0, z, F, R_p, not lit)
                if x_sw >= 0.0:
                    x_ev = x_sw
                    which = 0
            if near_ct:
                x_ct = _first_exit(1, z, F, R_p, contact)
                if 0.0 <= x_ct < x_ev:
                    x_ev = x_ct
                    which = 1
            if stop_kind == R_MAX:
                x_st = _x_rmax(z, F, R_p, 1.0)
            elif stop_kind == APEX:
                x_st = _x_apex(z, F, hs, 1.0, g, beta, contact)
            else:
                x_st = -1.0
            if 0.0 <= x_st < x_ev and t + x_st * hs >= t_fresh:
                x_ev = x_st
                which = 2
        x_end = 1.0 if which < 0 else x_ev
        t_step_end = t + x_end * hs
        # output samples and records on (t, t_step_end], from this step's dense output
        if dt_out > 0.0:
            k_last = out_k - 1
            while out_t0 + (k_last + 1) * dt_out <= t_step_end:
                k_last += 1
            if n_out + (k_last - out_k + 1) > n_out_max:
                status = OUT_FULL
                break
            while out_k <= k_last:
                t_o = out_t0 + out_k * dt_out
                x = (t_o - t) / hs
                if t_o >= record_from:
                    out[n_out, 0] = t_o
                    for i in range(4):
                        out[n_out, i + 1] = _dense(z, F, i, x)
                    out[n_out, 5] = phi_exact(t_o - t_a, phi_a, lit, I)
                    out[n_out, 6] = 1.0 if lit else 0.0
                    n_out += 1
                out_k += 1
        if dense:
            n_ev = _emit_records(ev, n_ev, t, hs, x_end, z, F, p, t_a, phi_a, lit, contact,
                                 record_from, record_mask, t_fresh,
                                 which == 2 and stop_kind == APEX)
        n_acc += 1
        aimed = False
        if onset_pending:
            h_onset = hs
            onset_pending = False
        if which < 0:
            for i in range(4):
                z[i] = znew[i]
                K[0, i] = K[12, i]
            t = t_end if last else t + hs
            if not last:
                fac = 10.0 if err == 0.0 else min(10.0, max(0.2, 0.9 * err ** -0.125))
                h = min(hs * fac, h_max)
            if contact:
                d = z[2] - z[0]
                if d > d_max:
                    d_max = d
                elif (z[3] - z[1] < -v_min and 0.0 < d < 0.5 * d_max
                      and n_ev + _EV_ROOM <= n_ev_max):
                    # cross the take-off boundary layer in sigma, down to sigma = 0 exactly
                    tau, n_out, n_ev, out_k, n_sig = _sigma_phase_call(
                        z, t, math.sqrt(d), 0.0, t_limit, p, t_a, phi_a, lit, sig_rtol, sig_atol,
                        out, out_t0, dt_out, n_out, out_k, ev, record_from, record_mask, n_ev,
                        stop_kind == R_MAX, W)
                    n_acc += n_sig
                    if tau > 0.0:
                        t = t + tau
                        contact = False
                        if t >= record_from and record_mask & (1 << CONTACT_OFF):
                            n_ev = _put_event(ev, n_ev, CONTACT_OFF, t, z[0], z[1], z[2], z[3],
                                              phi_exact(t - t_a, phi_a, lit, I))
                        if h_mem_flight > 0.0:
                            h = h_mem_flight
                    _f4(t, z, p, t_a, phi_a, lit, contact, False, 0.0, K, 0)
        else:
            # redo the step to end exactly at the event
            he = x_ev * hs
            if he > 0.0:
                _dop853_step_t(t, z, he, p, t_a, phi_a, lit, contact, K, znew, rtol, atol)
                for i in range(4):
                    z[i] = znew[i]
                t = t + he
            phi_e = phi_exact(t - t_a, phi_a, lit, I)
            h = min(max(hs, 1e-3 * h_max), h_max)
            if which == 0:
                lit = not lit
                phi_a = phi_e
                t_a = t
                kind = LIGHT_ON if lit else LIGHT_OFF
            elif which == 1:
                contact = not contact
                kind = CONTACT_ON if contact else CONTACT_OFF
                if contact:
                    h_mem_flight = h
                    onset_pending = True
                    if h_onset > 0.0:
                        h = h_onset
                elif h_mem_flight > 0.0:
                    h = h_mem_flight
            else:
                kind = stop_kind
            if which < 2 and t >= record_from and record_mask & (1 << kind):
                n_ev = _put_event(ev, n_ev, kind, t, z[0], z[1], z[2], z[3], phi_e)
            if which == 1 and contact:
                # cross the onset boundary layer in sigma = sqrt(d), up to half the estimated
                # deepest indentation (energy balance of the impact against the Hertz force)
                d_max = 0.0
                v = z[3] - z[1]
                if v > v_min and n_ev + _EV_ROOM <= n_ev_max:
                    d_est = (15.0 * v * v / (16.0 * p[E_] * math.sqrt(z[2]))) ** 0.4
                    tau, n_out, n_ev, out_k, n_sig = _sigma_phase_call(
                        z, t, 0.0, math.sqrt(0.5 * d_est), t_limit, p, t_a, phi_a, lit, sig_rtol,
                        sig_atol, out, out_t0, dt_out, n_out, out_k, ev, record_from,
                        record_mask, n_ev, stop_kind == R_MAX, W)
                    n_acc += n_sig
                    if tau > 0.0:
                        t = t + tau
                        d_max = z[2] - z[0]
                        h = min(tau, h_max)
                        onset_pending = False
            _f4(t, z, p, t_a, phi_a, lit, contact, False, 0.0, K, 0)
            if which == 2:
                status = STOPPED
                break
        if not (math.isfinite(z[0]) and math.isfinite(z[1]) and math.isfinite(z[2])
                and math.isfinite(z[3])):
            status = NONFINITE
            break
        if z[2] <= 0.0:
            status = NONPHYSICAL
            break
    for i in range(4):
        s[i] = z[i]
    s[4] = phi_exact(t - t_a, phi_a, lit, I)
    mode[0] = 1 if lit else 0
    mode[1] = 1 if contact else 0
    if resumable:
        mem[MEM_H_FLIGHT] = h_mem_flight
        mem[MEM_H_ONSET] = h_onset
        mem[MEM_ONSET_PENDING] = 1.0 if onset_pending else 0.0
        mem[MEM_AIMED] = 1.0 if aimed else 0.0
        mem[MEM_D_MAX] = d_max
        mem[MEM_T_A] = t_a
        mem[MEM_PHI_A] = phi_a
        # after a stop at an event, the next call must not record or stop at it again
        mem[MEM_T_FRESH] = t + 1e-6 if status == STOPPED else t_fresh
        mem[MEM_VALID] = 1.0
    return status, t, n_acc, n_rej, n_out, n_ev, h, out_k


#: The event integrator as a unit (:class:`_Unit`): compiled once for every caller (the env's
#: step, :func:`event_integrate`, :func:`event_integrate_resumable`), with arrays of any layout
#: but the scratch space's (C-contiguous, as :func:`work_space` makes it: the stages' rows).
_EVENT_CORE = _Unit(_event_core, (
    _A1, types.Array(_I64, 1, "A"), _A1, types.boolean, _F64, _F64, _A1, _F64, _I64, _F64, _F64,
    _F64, _I64, _I64, _A2, _F64, _F64, _A2, _F64, _I64, _C2))
_event_core_call = _EVENT_CORE.call


@jit
def initial_light(s, p):
    """The light flag for a state: lit while ``r > R_p``; on the boundary, lit if ``r`` rises."""
    R_p = p[R_P_]
    if abs(s[2] - R_p) <= 1e-12 * max(1.0, R_p):
        return 1 if s[3] > 0.0 else 0
    return 1 if s[2] > R_p else 0


@jit
def initial_mode(s, p, mode):
    """Set ``(lit, contact)`` from a state; on a boundary, the direction of motion decides.

    Call it at the start of a run, and again after changing ``R_p`` between calls.
    """
    mode[0] = initial_light(s, p)
    gap = s[0] - s[2]
    if abs(gap) <= 1e-12 * max(1.0, abs(s[2])):
        mode[1] = 1 if (s[1] - s[3]) < 0.0 else 0
    else:
        mode[1] = 1 if gap <= 0.0 else 0


# --------------------------------------------------------------------------------------------
# Batches across cores
# --------------------------------------------------------------------------------------------
@jit
def initial_modes(S, P):
    """The ``(lit, contact)`` flags of every row of a batch: :func:`initial_mode` per row."""
    M = np.zeros((S.shape[0], 2), dtype=np.int64)
    for k in range(S.shape[0]):
        initial_mode(S[k], P[k], M[k])
    return M


@pjit
def batch_integrate(S, M, T, T_END, H, P, rtol, atol, h_max, EV, N_EV, STATUS, RECORD_FROM,
                    record_mask, max_steps, stop_kind):
    """Advance many trajectories in parallel (numba ``prange`` over both cores), events only.

    Row ``k`` is one trajectory: state ``S[k]`` (5), modes ``M[k]`` (2), time ``T[k]``, step
    proposal ``H[k]`` and parameters ``P[k]`` (11) are advanced in place, up to ``T_END[k]``.
    Its events go to ``EV[k]`` (m, 7), their count to ``N_EV[k]``, its status to ``STATUS[k]``;
    events before ``RECORD_FROM[k]`` are not stored. On ``EV_FULL`` call again to continue.
    """
    n = S.shape[0]
    for k in prange(n):
        out = np.empty((0, N_OUT_COLS))
        res = event_integrate(S[k], M[k], T[k], T_END[k], P[k], rtol, atol, H[k], h_max, 0.0,
                              0.0, 0, out, EV[k], RECORD_FROM[k], record_mask, max_steps,
                              stop_kind)
        STATUS[k] = res[0]
        T[k] = res[1]
        N_EV[k] = res[5]
        H[k] = res[6]


@nogil_jit
def batch_integrate_nogil(S, M, T, T_END, H, P, rtol, atol, h_max, EV, N_EV, STATUS, RECORD_FROM,
                          record_mask, max_steps, stop_kind):
    """:func:`batch_integrate` on one thread with the GIL released: the same rows, the same
    results bit for bit (each row runs the same :func:`event_integrate`). Several Python
    threads each calling it on small slices of rows schedule the rows dynamically (an idle
    thread takes the next slice), where ``prange`` splits them statically."""
    for k in range(S.shape[0]):
        out = np.empty((0, N_OUT_COLS))
        res = event_integrate(S[k], M[k], T[k], T_END[k], P[k], rtol, atol, H[k], h_max, 0.0,
                              0.0, 0, out, EV[k], RECORD_FROM[k], record_mask, max_steps,
                              stop_kind)
        STATUS[k] = res[0]
        T[k] = res[1]
        N_EV[k] = res[5]
        H[k] = res[6]


@pjit
def batch_integrate_resumable(S, M, MEM, T, T_END, H, P, rtol, atol, h_max, EV, N_EV, STATUS,
                              RECORD_FROM, record_mask, max_steps):
    """:func:`batch_integrate` with exact resumes: :func:`event_integrate_resumable` per row.

    ``MEM[k]`` (:data:`N_MEM`) is row ``k``'s step memory (start with :func:`fresh_memory`),
    advanced in place with the rest; ``T[k]`` returns the end of the row's last step, at or
    just past ``T_END[k]``. A row's states and events do not depend on how its run is split
    into calls, nor on the size of ``EV``.
    """
    n = S.shape[0]
    for k in prange(n):
        out = np.empty((0, N_OUT_COLS))
        res = event_integrate_resumable(S[k], M[k], MEM[k], T[k], T_END[k], P[k], rtol, atol,
                                        H[k], h_max, 0.0, 0.0, 0, out, EV[k], RECORD_FROM[k],
                                        record_mask, max_steps, -1)
        STATUS[k] = res[0]
        T[k] = res[1]
        N_EV[k] = res[5]
        H[k] = res[6]


@pjit
def rk4_batch(S, t0, n_steps, h, P):
    """Bare RK4 (no events) over many trajectories in parallel, for the benchmark's baseline."""
    for k in prange(S.shape[0]):
        rk4_bare(S[k], t0, n_steps, h, P[k])


# --------------------------------------------------------------------------------------------
# The env's step kernel: one fused call advances every env of a batch by one decision
# --------------------------------------------------------------------------------------------
# Per env it applies the action to the parameters, integrates with event_integrate to the end of
# the decision (a fixed control_dt or the next maximum of r), turns the events of the step into
# the task's reward terms, keeps the apex history and the running episode metrics, and writes the
# float32 observation. batch_run spreads the envs over the cores (prange); serial_run is the same
# loop on one core for the single env. Both call _run_one, so an env gives bit-identical results
# alone or in a batch. The random draws of a reset (initial state, parameters) are made by the
# Python layer (lce_jump_env.env) and passed in. The layout constants below are shared with
# env.py, vector.py and tasks.py.

# JOB codes, one per env and call
SKIP = 0
STEP = 1
RESET = 2

# control modes
CTRL_INTENSITY = 0
CTRL_RADIUS = 1
CTRL_BOTH = 2

# decision modes
DEC_FIXED = 0
DEC_CYCLE = 1
DEC_APEX = 2

# float config cfg[]
C_DT, C_MAX_CYCLE, C_MIN_CYCLE, C_RTOL, C_ATOL, C_HMAX, C_I_BAND, C_RP_BAND, C_OBS_CLIP, \
    C_PERIOD_ATOL = range(10)
N_CFG = 10
# int config icfg[]
I_CONTROL, I_DECISION, I_MAX_STEPS, I_N_OBS_APEX, I_PERIOD_MAX = range(5)
N_ICFG = 5

# task vector (see tasks.py)
(TASK_ID, T_LAG, T_SIGMA, T_TOL, T_W_MAIN, T_W_CTRL, T_W_LIGHT, T_TARGET, T_WINDOW, T_W_TARGET,
 T_SIGMA_TARGET) = range(11)
TASK_HEIGHT, TASK_PERIODIC, TASK_CHAOTIC, TASK_TARGET = range(4)

# integer per-env counters CNT[k]
K_NHIST, K_NEP, K_STREAK, K_PERIOD, K_NSTEP = range(5)
N_CNT = 5
# float per-env accumulators ACC[k]; A_T_SWITCH: the time of the last light switch (a return
# counts toward success only while the beating lives: a switch within C_MAX_CYCLE before it)
A_SUM_H, A_SUM_REWARD, A_T_SWITCH = range(3)
N_ACC = 3

# per-step diagnostics DIAG[k]
D_APEX, D_NAPEX, D_CONTACT, D_LIT, D_STATUS, D_SUCCESS, D_ERR, D_I, D_RP, D_DT, D_T = range(11)
N_DIAG = 11

# reward terms TERMS[k]: main, ctrl, light
N_TERMS = 3

N_OBS_STATE = 6  # y, ydot, r, rdot, phi, lit
# obs_center / obs_scale hold 7 entries: the 5 state components, lit, apex height

_RECORD = (1 << APEX) | (1 << LIGHT_ON) | (1 << LIGHT_OFF)

#: status of a kernel call that ran without a problem (DONE or STOPPED of the integrator)
OK = 0

#: The per-env arrays of a batch, row ``k`` for env ``k`` (what :func:`_run_one` reads and
#: writes): job code ``JOB`` (SKIP, STEP, RESET), action ``A``, state ``S`` (5), modes ``M``
#: (2), time ``T``, step proposal ``H``, parameters ``P`` and nominal parameters ``PB`` (11),
#: warm-up time ``W``, apex history ``HIST``, counters ``CNT`` (N_CNT), accumulators ``ACC``
#: (N_ACC), event buffer ``EV``, observation ``OBS`` (float32), reward ``REW``, reward terms
#: ``TERMS`` (N_TERMS) and diagnostics ``DIAG`` (N_DIAG). A named tuple of arrays: numba
#: passes it as one argument, and its fields are read without cost inside the kernels.
EnvArrays = namedtuple("EnvArrays", ("JOB", "A", "S", "M", "T", "H", "P", "PB", "W", "HIST",
                                     "CNT", "ACC", "EV", "OBS", "REW", "TERMS", "DIAG"))
#: The constants of a batch: float config ``cfg`` (``C_*``), int config ``icfg`` (``I_*``), task
#: vector ``task`` (``T_*``), observation centre ``obs_c`` and scale ``obs_s`` (7 each).
EnvConsts = namedtuple("EnvConsts", ("cfg", "icfg", "task", "obs_c", "obs_s"))


@jit
def _clip1(a):
    if a > 1.0:
        return 1.0
    if a < -1.0:
        return -1.0
    return a


@jit
def _apply_action(a, pb, p, s, mode, icfg, cfg):
    """Map the clipped action onto the parameters; returns ``sum(a**2)/dim``."""
    control = icfg[I_CONTROL]
    j = 0
    sq = 0.0
    n = 0
    if control == CTRL_INTENSITY or control == CTRL_BOTH:
        u = _clip1(a[0])
        p[I_] = max(0.0, pb[I_] + cfg[C_I_BAND] * u)
        sq += u * u
        n += 1
        j = 1
    if control == CTRL_RADIUS or control == CTRL_BOTH:
        u = _clip1(a[j])
        rp = pb[R_P_] + cfg[C_RP_BAND] * u
        sq += u * u
        n += 1
        if rp != p[R_P_]:
            p[R_P_] = rp
            mode[0] = initial_light(s, p)
    return sq / n


@jit
def _detect_period(hist, n, kmax, atol):
    """Smallest period k <= kmax of the newest returns (analysis.detect_period's rule), or 0."""
    L = hist.shape[0]
    n_av = min(n, L)
    for k in range(1, kmax + 1):
        m = min(max(4 * k, 16), n_av - k)
        if m < max(2 * k, 4):
            break
        ok = True
        for i in range(m):
            a = hist[(n - 1 - i) % L]
            b = hist[(n - 1 - i - k) % L]
            if not abs(a - b) <= atol:
                ok = False
                break
        if ok:
            return k
    return 0


@jit
def _return_reward(task, hist, n):
    """Reward, error and success flag of the newest return hist[(n-1) % L] (see tasks.py)."""
    L = hist.shape[0]
    hn = hist[(n - 1) % L]
    tid = int(task[TASK_ID])
    w = task[T_W_MAIN]
    if tid == TASK_HEIGHT:  # T_TARGET holds the height task's offset
        return w * (hn - task[T_TARGET]), math.nan, False
    if tid == TASK_PERIODIC:
        k = int(task[T_LAG])
        shaping = 0.0
        if task[T_W_TARGET] != 0.0:
            shaping = task[T_W_TARGET] * math.exp(-abs(hn - task[T_TARGET]) / task[T_SIGMA_TARGET])
        if n <= k or k >= L:
            return shaping, math.nan, False
        e = abs(hn - hist[(n - 1 - k) % L])
        return w * math.exp(-e / task[T_SIGMA]) + shaping, e, e < task[T_TOL]
    if tid == TASK_CHAOTIC:
        if n < 2:
            return 0.0, math.nan, False
        jmax = min(int(task[T_LAG]), n - 1, L - 1)
        d = math.inf
        for j in range(1, jmax + 1):
            d = min(d, abs(hn - hist[(n - 1 - j) % L]))
        return w * min(1.0, d / task[T_SIGMA]), d, d > task[T_TOL]
    # TASK_TARGET
    e = abs(hn - task[T_TARGET])
    return w * math.exp(-e / task[T_SIGMA]), e, e < task[T_TOL]


@jit
def _advance(k, b, c, t_end, stop_kind, episode, out, Wk):
    """Integrate env k of the batch ``b`` (:data:`EnvArrays`, constants ``c``:
    :data:`EnvConsts`) to ``t_end`` (or the stop event); digest apexes and light switches.

    ``out`` (float64[6]) receives: main reward, number of apexes, last apex height, last return
    error, time lit, last return's success flag. Returns the integrator status mapped to OK.
    ``Wk`` is the integrator's scratch space (:func:`work_space`).
    """
    S, M, T, H, P, EV, HIST, CNT, ACC = b.S, b.M, b.T, b.H, b.P, b.EV, b.HIST, b.CNT, b.ACC
    task, cfg, icfg = c.task, c.cfg, c.icfg
    s = S[k]
    mode = M[k]
    p = P[k]
    ev = EV[k]
    hist = HIST[k]
    L = hist.shape[0]
    no_out = Wk[0:0]  # no output grid
    t_start = T[k]
    lit = mode[0] != 0
    t_mark = t_start
    tau_lit = 0.0
    main = 0.0
    n_apex = 0
    last_h = math.nan
    last_e = math.nan
    last_ok = math.nan
    kmax = icfg[I_PERIOD_MAX]
    status = OK
    while True:
        res = _event_core_call(s, mode, Wk[W_MEM], False, T[k], t_end, p, H[k], 0, cfg[C_RTOL],
                               cfg[C_ATOL], cfg[C_HMAX], icfg[I_MAX_STEPS], stop_kind, no_out,
                               0.0, 0.0, ev, T[k], _RECORD, Wk)
        st = res[0]
        T[k] = res[1]
        n_ev = res[5]
        H[k] = res[6]
        for i in range(n_ev):
            kind = int(ev[i, 0])
            te = ev[i, 1]
            if kind == APEX:
                h = ev[i, 2]
                n = CNT[k, K_NHIST] + 1
                CNT[k, K_NHIST] = n
                hist[(n - 1) % L] = h
                CNT[k, K_PERIOD] = _detect_period(hist, n, kmax, cfg[C_PERIOD_ATOL])
                if episode:
                    r, e, good = _return_reward(task, hist, n)
                    # a balloon whose beating died still hops on the elastic substrate with
                    # equal tiny apexes: those returns are no success
                    good = good and te - ACC[k, A_T_SWITCH] < cfg[C_MAX_CYCLE]
                    main += r
                    n_apex += 1
                    last_h = h
                    last_e = e
                    CNT[k, K_NEP] += 1
                    ACC[k, A_SUM_H] += h
                    CNT[k, K_STREAK] = CNT[k, K_STREAK] + 1 if good else 0
                    last_ok = 1.0 if good else 0.0
            elif kind == LIGHT_ON:
                lit = True
                t_mark = te
                ACC[k, A_T_SWITCH] = te
            elif kind == LIGHT_OFF:
                if lit:
                    tau_lit += te - t_mark
                lit = False
                ACC[k, A_T_SWITCH] = te
        if st == EV_FULL:
            continue
        if st == STOPPED:
            if T[k] - t_start < cfg[C_MIN_CYCLE]:
                continue  # the maximum of r the last decision stopped at: go on to the next
            break
        if st != DONE:
            status = st
        break
    if lit:
        tau_lit += T[k] - t_mark
    out[0] = main
    out[1] = n_apex
    out[2] = last_h
    out[3] = last_e
    out[4] = tau_lit
    out[5] = last_ok
    return status


@jit
def _finite5(s):
    for i in range(5):
        if not math.isfinite(s[i]):
            return False
    return s[2] > 0.0


@jit
def _write_obs(k, b, c):
    """The observation of env k of the batch ``b`` into ``b.OBS[k]``."""
    S, M, HIST, CNT, OBS = b.S, b.M, b.HIST, b.CNT, b.OBS
    obs_c, obs_s, icfg = c.obs_c, c.obs_s, c.icfg
    clip = c.cfg[C_OBS_CLIP]
    s = S[k]
    for i in range(5):
        v = (s[i] - obs_c[i]) / obs_s[i]
        OBS[k, i] = min(clip, max(-clip, v))
    OBS[k, 5] = (M[k, 0] - obs_c[5]) / obs_s[5]
    hist = HIST[k]
    L = hist.shape[0]
    n = CNT[k, K_NHIST]
    for j in range(icfg[I_N_OBS_APEX]):
        if j < n and j < L:
            v = (hist[(n - 1 - j) % L] - obs_c[6]) / obs_s[6]
            OBS[k, N_OBS_STATE + j] = min(clip, max(-clip, v))
        else:
            OBS[k, N_OBS_STATE + j] = 0.0


@jit
def _run_one(k, b, c):
    """Run the job of env k of the batch ``b`` (:data:`EnvArrays`) with the constants ``c``
    (:data:`EnvConsts`): skip, step under the action ``b.A[k]``, or reset."""
    S, M, T, H, P, PB, W, CNT, ACC = b.S, b.M, b.T, b.H, b.P, b.PB, b.W, b.CNT, b.ACC
    REW, TERMS, DIAG = b.REW, b.TERMS, b.DIAG
    cfg, icfg, task = c.cfg, c.icfg, c.task
    job = b.JOB[k]
    if job == SKIP:
        return
    Wk = work_space()
    out = Wk[W_OUT]
    s_prev = Wk[W_PREV]
    for i in range(5):
        s_prev[i] = S[k, i]
    m_prev0 = M[k, 0]
    m_prev1 = M[k, 1]
    status = OK
    d = DIAG[k]
    if job == RESET:
        for i in range(11):
            P[k, i] = PB[k, i]
        initial_mode(S[k], P[k], M[k])
        for i in range(CNT.shape[1]):
            CNT[k, i] = 0
        for i in range(ACC.shape[1]):
            ACC[k, i] = 0.0
        T[k] = -W[k]
        ACC[k, A_T_SWITCH] = T[k]  # the start counts as a switch
        H[k] = 1e-3
        if W[k] > 0.0:
            status = _advance(k, b, c, 0.0, -1, False, out, Wk)
        if status == OK and icfg[I_DECISION] == DEC_CYCLE:
            # one decision per beating cycle: start the episode on the Poincare section too
            status = _advance(k, b, c, T[k] + cfg[C_MAX_CYCLE], R_MAX, False, out, Wk)
        elif status == OK and icfg[I_DECISION] == DEC_APEX:
            # one decision per apex of a jump: start the episode at an apex
            status = _advance(k, b, c, T[k] + cfg[C_MAX_CYCLE], APEX, False, out, Wk)
        ACC[k, A_T_SWITCH] -= T[k]  # into the episode's clock, which starts here
        T[k] = 0.0
        REW[k] = 0.0
        for i in range(TERMS.shape[1]):
            TERMS[k, i] = 0.0
        d[D_APEX] = math.nan
        d[D_NAPEX] = 0.0
        d[D_ERR] = math.nan
        d[D_SUCCESS] = math.nan
        d[D_DT] = 0.0
        sq = 0.0
    else:
        sq = _apply_action(b.A[k], PB[k], P[k], S[k], M[k], icfg, cfg)
        t0 = T[k]
        if icfg[I_DECISION] == DEC_CYCLE:
            status = _advance(k, b, c, t0 + cfg[C_MAX_CYCLE], R_MAX, True, out, Wk)
        elif icfg[I_DECISION] == DEC_APEX:
            status = _advance(k, b, c, t0 + cfg[C_MAX_CYCLE], APEX, True, out, Wk)
        else:
            status = _advance(k, b, c, t0 + cfg[C_DT], -1, True, out, Wk)
        dt = T[k] - t0
        r_main = out[0]
        r_ctrl = 0.0 - task[T_W_CTRL] * sq * dt  # 0.0 - x: no negative zero
        r_light = 0.0 - task[T_W_LIGHT] * P[k, I_] * out[4]
        TERMS[k, 0] = r_main
        TERMS[k, 1] = r_ctrl
        TERMS[k, 2] = r_light
        REW[k] = r_main + r_ctrl + r_light
        ACC[k, A_SUM_REWARD] += REW[k]
        CNT[k, K_NSTEP] += 1
        d[D_APEX] = out[2]
        d[D_NAPEX] = out[1]
        d[D_ERR] = out[3]
        d[D_DT] = dt
        if task[T_WINDOW] > 0:
            # the last returns met the criterion, and the balloon still beats
            beating = T[k] - ACC[k, A_T_SWITCH] < cfg[C_MAX_CYCLE]
            d[D_SUCCESS] = 1.0 if CNT[k, K_STREAK] >= task[T_WINDOW] and beating else 0.0
        else:
            d[D_SUCCESS] = math.nan
    if status == OK and not _finite5(S[k]):
        status = NONFINITE
    if status != OK and not _finite5(S[k]):
        # never hand out a non-finite observation: fall back to the state before the call
        for i in range(5):
            S[k, i] = s_prev[i]
        M[k, 0] = m_prev0
        M[k, 1] = m_prev1
    d[D_STATUS] = status
    d[D_CONTACT] = M[k, 1]
    d[D_LIT] = M[k, 0]
    d[D_I] = P[k, I_]
    d[D_RP] = P[k, R_P_]
    d[D_T] = T[k]
    _write_obs(k, b, c)


@pjit
def batch_run_env(b, c):
    """Run the job of every env (skip, step or reset) of the batch ``b`` (:data:`EnvArrays`)
    with the constants ``c`` (:data:`EnvConsts`) in parallel over the cores."""
    for k in prange(b.JOB.shape[0]):
        _run_one(k, b, c)


@jit
def serial_run_env(b, c):
    """The same as :func:`batch_run_env` on one core (the single env; small batches)."""
    for k in range(b.JOB.shape[0]):
        _run_one(k, b, c)


# (the tuples are built in a kernel and handed to the prange loop as arguments: numba's parfor
# lowering does not take a tuple that a call inside the same kernel returned)
@jit
def batch_run(JOB, A, S, M, T, H, P, PB, W, HIST, CNT, ACC, EV, OBS, REW, TERMS, DIAG, cfg, icfg,
              task, obs_c, obs_s):
    """:func:`batch_run_env` on the arrays of :data:`EnvArrays` and :data:`EnvConsts` in their
    order: run the job of every env (skip, step or reset) in parallel over the cores."""
    batch_run_env(EnvArrays(JOB, A, S, M, T, H, P, PB, W, HIST, CNT, ACC, EV, OBS, REW, TERMS,
                            DIAG), EnvConsts(cfg, icfg, task, obs_c, obs_s))


@jit
def serial_run(JOB, A, S, M, T, H, P, PB, W, HIST, CNT, ACC, EV, OBS, REW, TERMS, DIAG, cfg, icfg,
               task, obs_c, obs_s):
    """The same as :func:`batch_run` on one core (the single env; small batches)."""
    serial_run_env(EnvArrays(JOB, A, S, M, T, H, P, PB, W, HIST, CNT, ACC, EV, OBS, REW, TERMS,
                             DIAG), EnvConsts(cfg, icfg, task, obs_c, obs_s))


# The same kernels on the arrays packed in a few blocks (what BalloonBatch holds): a call with
# seven arguments instead of 22 (numba's dispatch costs about 0.1 us per argument, a large part
# of a single env's step). Columns of the float block FB, one row per env; the action columns
# come last (their number depends on the control).
FB_S = 0  # state, 5
FB_T = 5
FB_H = 6
FB_P = 7  # parameters, 11
FB_PB = 18  # nominal parameters, 11
FB_W = 29
FB_ACC = 30  # N_ACC
FB_REW = 33
FB_TERMS = 34  # N_TERMS
FB_DIAG = 37  # N_DIAG
FB_HIST = 48  # the apex history, its length set by the caller
# columns of the int block IB
IB_JOB = 0
IB_M = 1  # 2
IB_CNT = 3  # N_CNT
N_IB = 8
# the constant float vector CF: cfg, task, obs_c, obs_s
CF_CFG = 0
CF_TASK = N_CFG
CF_OBS_C = CF_TASK + 11
CF_OBS_S = CF_OBS_C + 7
N_CF = CF_OBS_S + 7


@jit
def _unpack(IB, FB, EV, OBS, CF, icfg, n_hist):
    """The views of the packed blocks that :func:`_run_one` takes: (:data:`EnvArrays`,
    :data:`EnvConsts`)."""
    h1 = FB_HIST + n_hist
    b = EnvArrays(IB[:, IB_JOB], FB[:, h1:], FB[:, FB_S:FB_S + 5], IB[:, IB_M:IB_M + 2],
                  FB[:, FB_T], FB[:, FB_H], FB[:, FB_P:FB_P + 11], FB[:, FB_PB:FB_PB + 11],
                  FB[:, FB_W], FB[:, FB_HIST:h1], IB[:, IB_CNT:IB_CNT + N_CNT],
                  FB[:, FB_ACC:FB_ACC + N_ACC], EV, OBS, FB[:, FB_REW],
                  FB[:, FB_TERMS:FB_TERMS + N_TERMS], FB[:, FB_DIAG:FB_DIAG + N_DIAG])
    c = EnvConsts(CF[CF_CFG:CF_CFG + N_CFG], icfg, CF[CF_TASK:CF_OBS_C], CF[CF_OBS_C:CF_OBS_S],
                  CF[CF_OBS_S:N_CF])
    return b, c


@jit
def batch_run_blocks(IB, FB, EV, OBS, CF, icfg, n_hist):
    """:func:`batch_run` on the packed blocks (columns ``FB_*``, ``IB_*``, ``CF_*``)."""
    b, c = _unpack(IB, FB, EV, OBS, CF, icfg, n_hist)
    batch_run_env(b, c)


@jit
def serial_run_blocks(IB, FB, EV, OBS, CF, icfg, n_hist, a0):
    """:func:`serial_run` on the packed blocks (the single env; small batches).

    A non-empty ``a0`` (1-d) steps row 0 under it: it is put into the row's action columns and
    the row's job set to ``STEP`` first (the single env's step in one call). Returns False,
    having changed nothing, if an entry of ``a0`` is not finite. The single env's reset and
    step are one compiled kernel (each kernel compiles everything it calls once more).
    """
    for j in range(a0.shape[0]):
        if not math.isfinite(a0[j]):
            return False
    if a0.shape[0] > 0:
        h1 = FB_HIST + n_hist
        for j in range(a0.shape[0]):
            FB[0, h1 + j] = np.float64(a0[j])
        IB[0, IB_JOB] = STEP
    b, c = _unpack(IB, FB, EV, OBS, CF, icfg, n_hist)
    for k in range(b.JOB.shape[0]):
        _run_one(k, b, c)
    return True


# --------------------------------------------------------------------------------------------
# The vector env's bookkeeping around a step: one call instead of a few dozen NumPy operations
# --------------------------------------------------------------------------------------------
# Rows of the blocks that vector_post fills. Float block: the reward, then the float info values.
VP_REWARD, VP_T, VP_INTENSITY, VP_RP, VP_TERM0, VP_TERM1, VP_TERM2, VP_APEX, VP_ERR, \
    VP_MEAN_H = range(10)
N_VP_F = 10
# int block: the int info values
VP_NAPEX, VP_NEP, VP_PERIOD = range(3)
N_VP_I = 3
# bool block: terminated, truncated, done, the bool info values, then one mask row per info key
VP_TERMINATED, VP_TRUNCATED, VP_DONE, VP_CONTACT, VP_LIT, VP_SUCCESS, VP_FAILED = range(7)
(VP_M_T, VP_M_CONTACT, VP_M_LIT, VP_M_INTENSITY, VP_M_RP, VP_M_NAPEX, VP_M_TERM0, VP_M_TERM1,
 VP_M_TERM2, VP_M_APEX, VP_M_ERR, VP_M_SUCCESS, VP_M_MEAN_H, VP_M_NEP, VP_M_PERIOD,
 VP_M_FAILED) = range(7, 23)
N_VP_B = 23
# the counts vector_post returns
VP_N_SOME, VP_N_STEPPED, VP_N_APEX, VP_N_ERR, VP_N_FAILED, VP_N_DONE = range(6)


@jit
def copy_actions(src, dst):
    """``dst[:] = src`` (2-d, cast to float64); returns whether every value is finite."""
    ok = True
    for k in range(dst.shape[0]):
        for j in range(dst.shape[1]):
            v = np.float64(src[k, j])
            dst[k, j] = v
            if not math.isfinite(v):
                ok = False
    return ok


@jit
def vector_post(CF_, CI_, STEPS, max_steps, stepped, reset, FB, IB, BB):
    """After a batch call: episode steps, ``terminated`` / ``truncated``, rewards and the
    values and masks of the vector env's info arrays, into the fresh blocks ``FB`` (float64,
    :data:`N_VP_F` rows), ``IB`` (int64, :data:`N_VP_I`) and ``BB`` (bool, :data:`N_VP_B`).

    ``CF_``, ``CI_`` are the float and int blocks of the batch (columns ``FB_*``, ``IB_*``).
    Env ``k`` was stepped (``stepped[k]``, its ``STEPS[k]`` counted) or reset (``reset[k]``)
    in the call. Where an info key does not apply to an env its value is 0 (False) and its
    mask False, as ``SyncVectorEnv`` leaves it. ``max_steps < 0``: no truncation. Returns the
    counts (envs with the reset keys, stepped, with an apex, with a return error, failed,
    done).
    """
    DIAG = CF_[:, FB_DIAG:FB_DIAG + N_DIAG]
    TERMS = CF_[:, FB_TERMS:FB_TERMS + N_TERMS]
    ACC = CF_[:, FB_ACC:FB_ACC + N_ACC]
    REW = CF_[:, FB_REW]
    CNT = CI_[:, IB_CNT:IB_CNT + N_CNT]
    n = DIAG.shape[0]
    n_some = 0
    n_st = 0
    n_had = 0
    n_err = 0
    n_fail = 0
    n_done = 0
    for k in range(n):
        d = DIAG[k]
        st = stepped[k]
        some = st or reset[k]
        if some:
            n_some += 1
        if st:
            n_st += 1
            STEPS[k] += 1
        term = st and d[D_STATUS] != OK
        trunc = st and not term and max_steps >= 0 and STEPS[k] >= max_steps
        BB[VP_TERMINATED, k] = term
        BB[VP_TRUNCATED, k] = trunc
        BB[VP_DONE, k] = term or trunc
        if term or trunc:
            n_done += 1
        FB[VP_REWARD, k] = REW[k] if st else 0.0
        # the keys of a reset and of a step
        FB[VP_T, k] = d[D_T] if some else 0.0
        FB[VP_INTENSITY, k] = d[D_I] if some else 0.0
        FB[VP_RP, k] = d[D_RP] if some else 0.0
        BB[VP_CONTACT, k] = some and d[D_CONTACT] != 0.0
        BB[VP_LIT, k] = some and d[D_LIT] != 0.0
        for m in (VP_M_T, VP_M_CONTACT, VP_M_LIT, VP_M_INTENSITY, VP_M_RP):
            BB[m, k] = some
        # the keys of a step
        napex = np.int64(d[D_NAPEX]) if st else 0
        IB[VP_NAPEX, k] = napex
        FB[VP_TERM0, k] = TERMS[k, 0] if st else 0.0
        FB[VP_TERM1, k] = TERMS[k, 1] if st else 0.0
        FB[VP_TERM2, k] = TERMS[k, 2] if st else 0.0
        had = st and napex > 0
        err = d[D_ERR]
        has_err = had and not math.isnan(err)
        if had:
            n_had += 1
        if has_err:
            n_err += 1
        FB[VP_APEX, k] = d[D_APEX] if had else 0.0
        FB[VP_ERR, k] = err if has_err else 0.0
        BB[VP_M_APEX, k] = had
        BB[VP_M_ERR, k] = has_err
        BB[VP_SUCCESS, k] = st and d[D_SUCCESS] == 1.0
        nep = CNT[k, K_NEP] if st else 0
        IB[VP_NEP, k] = nep
        IB[VP_PERIOD, k] = CNT[k, K_PERIOD] if st else 0
        FB[VP_MEAN_H, k] = ACC[k, A_SUM_H] / max(nep, 1) if st else 0.0
        for m in (VP_M_NAPEX, VP_M_TERM0, VP_M_TERM1, VP_M_TERM2, VP_M_SUCCESS, VP_M_MEAN_H,
                  VP_M_NEP, VP_M_PERIOD):
            BB[m, k] = st
        BB[VP_FAILED, k] = term
        BB[VP_M_FAILED, k] = term
        if term:
            n_fail += 1
    return n_some, n_st, n_had, n_err, n_fail, n_done


# --------------------------------------------------------------------------------------------
# Analysis kernels
# --------------------------------------------------------------------------------------------
# The two-trajectory conditional Lyapunov exponent, for many pairs in one parallel call (a
# Python loop over chunks would pay the parallel launch cost once per chunk); used by
# lce_jump_env.analysis.conditional_lyapunov.

@pjit
def lyapunov_pairs(S, M, T, H, P, t_end, tau, d0, U, rtol, atol, h_max, max_steps_chunk,
                   LOGS, DTS, N_REN, STATUS, EVR, N_EVR, record_mask):
    """Two-trajectory conditional Lyapunov exponent of the height, for each row in parallel.

    Row ``k``: reference state ``S[k]`` with modes ``M[k]`` at time ``T[k]``, step proposal
    ``H[k]``, parameters ``P[k]``; ``U[k]`` is the unit direction of the first displacement in
    ``(y, ydot)``. Both trajectories advance in chunks of ``tau`` to ``t_end``; after each
    chunk the ``(y, ydot)`` separation ``d`` is measured and, when both are in the same contact
    mode (or ``d > 1e4 d0``, or at the end), ``log(d/d0)`` and the time since the last
    renormalisation are stored in ``LOGS[k], DTS[k]`` and the partner is reset to distance
    ``d0`` along the separation with the reference's beating ``(r, rdot, phi)`` and light mode.
    ``N_REN[k]`` counts the stored entries; ``STATUS[k]`` is the first non-DONE integrator
    status (0 if none). The reference trajectory's events of the kinds in ``record_mask`` go to
    ``EVR[k]`` (as many as fit), their count to ``N_EVR[k]``: the regime of the very run whose
    exponent is measured (its chunked integration takes other steps than one long run).
    """
    n = S.shape[0]
    n_max = LOGS.shape[1]
    for k in prange(n):
        out = np.empty((0, N_OUT_COLS))
        ev = np.empty((8, N_EV_COLS))
        ev_ref = np.empty((64, N_EV_COLS))
        n_rec = 0
        m_rec = EVR.shape[1]
        sa = S[k].copy()
        ma = M[k].copy()
        sb = sa.copy()
        sb[0] += d0 * U[k, 0]
        sb[1] += d0 * U[k, 1]
        mb = ma.copy()
        initial_mode(sb, P[k], mb)
        mb[0] = ma[0]
        t = T[k]
        ha = H[k]
        hb = H[k]
        t_last = t
        nr = 0
        STATUS[k] = 0
        n_chunks = int(math.ceil((t_end - t) / tau - 1e-9))
        for c in range(n_chunks):
            t_next = min(t + tau, t_end) if c < n_chunks - 1 else t_end
            ra = event_integrate(sa, ma, t, t_next, P[k], rtol, atol, ha, h_max, 0.0, 0.0, 0,
                                    out, ev_ref, t, record_mask, max_steps_chunk, -1)
            for j in range(ra[5]):
                if n_rec < m_rec:
                    for col in range(N_EV_COLS):
                        EVR[k, n_rec, col] = ev_ref[j, col]
                    n_rec += 1
            rb = event_integrate(sb, mb, t, t_next, P[k], rtol, atol, hb, h_max, 0.0, 0.0, 0,
                                    out, ev, np.inf, 0, max_steps_chunk, -1)
            if ra[0] != DONE or rb[0] != DONE:
                N_EVR[k] = n_rec
                STATUS[k] = ra[0] if ra[0] != DONE else rb[0]
                break
            ha = ra[6]
            t = t_next
            dy = sb[0] - sa[0]
            dv = sb[1] - sa[1]
            d = math.sqrt(dy * dy + dv * dv)
            last = c == n_chunks - 1
            if d == 0.0:
                # merged to machine precision (superstable): count it and displace again
                if nr < n_max:
                    LOGS[k, nr] = math.log(1e-16)
                    DTS[k, nr] = t - t_last
                    nr += 1
                t_last = t
                for i in range(5):
                    sb[i] = sa[i]
                sb[0] += d0 * U[k, 0]
                sb[1] += d0 * U[k, 1]
                initial_mode(sb, P[k], mb)
                mb[0] = ma[0]
                hb = ha
                continue
            if mb[1] == ma[1] or d > 1e4 * d0 or last:
                if nr < n_max:
                    LOGS[k, nr] = math.log(d / d0)
                    DTS[k, nr] = t - t_last
                    nr += 1
                t_last = t
                sb[0] = sa[0] + dy * (d0 / d)
                sb[1] = sa[1] + dv * (d0 / d)
                for i in range(2, 5):
                    sb[i] = sa[i]
                initial_mode(sb, P[k], mb)
                mb[0] = ma[0]
                hb = ha
            else:
                hb = rb[6]
        N_REN[k] = nr
        N_EVR[k] = n_rec
