"""Dimensionless parameters of the LCE balloon model (Sun, Dai, Li, Xu, Polymers 2023, 15, 4651).

All quantities are the paper's dimensionless ones (Section 2.3): lengths in units of the
stress-free radius ``r0``, time in units of the cis-to-trans relaxation time ``T0``. The defaults
are the base set of Section 4.

>>> from lce_jump_env import BalloonParams
>>> BalloonParams(I=0.51).I
0.51
"""

from __future__ import annotations

import math
from typing import Any, Mapping, NamedTuple

import numpy as np

__all__ = [
    "check_levels",
    "BalloonParams",
    "PARAM_NAMES",
    "DEFAULT_STATE0",
    "STATE_NAMES",
    "dark_equilibrium_radius",
    "equilibrium_radius",
    "from_si",
    "as_real_array",
    "check_number",
    "as_options",
]


class _Fields(NamedTuple):
    C0: float = 0.4  # contraction coefficient: eps_L = -C0*phi (Eq. 9)
    V_L: float = 0.8  # LCE volume, V_L/(4 pi r0^3) (Eq. 16)
    P_ext: float = 0.3  # external pressure, P_ext/E_eff (Eq. 16)
    beta: float = 0.05  # air damping of the height, beta*T0/m (Eq. 15)
    n1: float = 0.6  # amount of gas, 3 n1 R T/(4 pi E_eff r0^3) (Eq. 16)
    rho_L: float = 1.0  # LCE mass density, rho r0^2/(E_eff T0^2) (Eq. 16)
    alpha: float = 0.1  # radial (beating) damping, alpha r0/(E_eff T0) (Eq. 16)
    E: float = 10000.0  # equivalent Hertz modulus, E T0^2 r0/m (Eqs. 1, 15)
    g: float = 0.8  # gravitational acceleration, g T0^2/r0 (Eq. 15)
    R_p: float = 1.2  # painting radius r_p/r0: lit while r > R_p (self-shading, Section 2.1)
    I: float = 0.5  # light intensity eta0*T0*I (Eqs. 17-18)


PARAM_NAMES: tuple[str, ...] = _Fields._fields

#: What each parameter means, for error messages, the CLI and the docs.
PARAM_DOCS: dict[str, str] = {
    "C0": "contraction coefficient, eps_L = -C0*phi (Eq. 9); in [0, 1)",
    "V_L": "dimensionless LCE volume V_L/(4 pi r0^3) (Eq. 16); > 0",
    "P_ext": "dimensionless external pressure P_ext/E_eff (Eq. 16); >= 0",
    "beta": "air damping coefficient of the height beta*T0/m (Eq. 15); >= 0",
    "n1": "dimensionless amount of gas 3 n1 R T/(4 pi E_eff r0^3) (Eq. 16); > 0",
    "rho_L": "dimensionless LCE mass density rho r0^2/(E_eff T0^2) (Eq. 16); > 0",
    "alpha": "beating (radial) damping coefficient alpha r0/(E_eff T0) (Eq. 16); >= 0",
    "E": "equivalent elastic modulus of the Hertz contact E T0^2 r0/m (Eq. 15); > 0",
    "g": "gravitational acceleration g T0^2/r0 (Eq. 15); > 0",
    "R_p": "painting radius r_p/r0: the coating is open (lit) while r > R_p; > 0",
    "I": "light intensity eta0 T0 I (Eqs. 17-18); >= 0",
}

# (lower bound, lower inclusive, upper bound, upper inclusive)
_BOUNDS: dict[str, tuple[float, bool, float, bool]] = {
    "C0": (0.0, True, 1.0, False),
    "V_L": (0.0, False, math.inf, False),
    "P_ext": (0.0, True, math.inf, False),
    "beta": (0.0, True, math.inf, False),
    "n1": (0.0, False, math.inf, False),
    "rho_L": (0.0, False, math.inf, False),
    "alpha": (0.0, True, math.inf, False),
    "E": (0.0, False, math.inf, False),
    "g": (0.0, False, math.inf, False),
    "R_p": (0.0, False, math.inf, False),
    "I": (0.0, True, math.inf, False),
}

#: Names of the state components, in the order the kernels use.
STATE_NAMES: tuple[str, ...] = ("y", "ydot", "r", "rdot", "phi")

#: The project's default initial state (the paper does not state one): the stress-free balloon
#: (r = 1, no cis isomers) released from rest with its centre 0.5 above contact (y = 1.5).
#: From here the balloon overshoots past R_p and the beating grows onto the self-sustained limit
#: cycle. A balloon at rest at its dark equilibrium (r ~ 1.115 < R_p) instead never moves.
DEFAULT_STATE0: tuple[float, float, float, float, float] = (1.5, 0.0, 1.0, 0.0, 0.0)


def _check(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"BalloonParams.{name} must be a real number, got {value!r}")
    x = float(value)
    lo, lo_inc, hi, hi_inc = _BOUNDS[name]
    if not math.isfinite(x):
        raise ValueError(f"BalloonParams.{name} must be finite, got {x!r} ({PARAM_DOCS[name]})")
    ok_lo = x >= lo if lo_inc else x > lo
    ok_hi = x <= hi if hi_inc else x < hi
    if not (ok_lo and ok_hi):
        lb = "[" if lo_inc else "("
        ub = "]" if hi_inc else ")"
        raise ValueError(
            f"BalloonParams.{name} = {x!r} is outside its physical range {lb}{lo:g}, {hi:g}{ub}: "
            f"{PARAM_DOCS[name]}"
        )
    return x


class BalloonParams(_Fields):
    """The eleven dimensionless parameters of the model, defaulting to the paper's Section 4 base.

    Fields carry the paper's symbols: ``C0, V_L, P_ext, beta, n1, rho_L, alpha, E, g, R_p, I``.
    Every value is coerced to ``float`` and checked: a non-finite or non-physical value or an
    unknown name raises an error naming the field. ``params.replace(I=0.51)`` makes a validated
    variant. Being a ``NamedTuple`` it is immutable, hashable and picklable.

    Examples
    --------
    >>> p = BalloonParams(I=0.47)
    >>> p.replace(C0=0.39).C0
    0.39
    """

    __slots__ = ()

    def __new__(cls, *args: float, **kwargs: float) -> "BalloonParams":
        if len(args) > len(PARAM_NAMES):
            raise TypeError(f"BalloonParams takes at most {len(PARAM_NAMES)} values, got {len(args)}")
        unknown = [k for k in kwargs if k not in PARAM_NAMES]
        if unknown:
            raise TypeError(
                f"unknown BalloonParams field(s) {unknown}; valid names are {list(PARAM_NAMES)}"
            )
        values = dict(zip(PARAM_NAMES, _Fields()))
        for name, v in zip(PARAM_NAMES, args):
            values[name] = v
        for name, v in kwargs.items():
            if name in PARAM_NAMES[: len(args)]:
                raise TypeError(f"BalloonParams got multiple values for field {name!r}")
            values[name] = v
        return super().__new__(cls, *(_check(n, values[n]) for n in PARAM_NAMES))

    def replace(self, **changes: float) -> "BalloonParams":
        """Return a validated copy with some fields changed."""
        return type(self)(**{**self._asdict(), **changes})

    _replace = replace  # namedtuple's own _replace would bypass validation

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any] | None) -> "BalloonParams":
        """Build from a mapping of field names (unknown names are an error)."""
        return cls(**dict(mapping or {}))

    def as_array(self) -> np.ndarray:
        """The parameters as the flat float64 array the numba kernels take."""
        return np.array(self, dtype=np.float64)

    def __reduce__(self):  # pickle through the validating constructor
        return (type(self), tuple(self))


def as_params(params: BalloonParams | Mapping[str, Any] | None) -> BalloonParams:
    """Coerce ``None`` (the Section 4 base), a mapping or a ``BalloonParams`` to ``BalloonParams``."""
    if params is None:
        return BalloonParams()
    if isinstance(params, BalloonParams):
        return params
    if isinstance(params, Mapping):
        return BalloonParams.from_mapping(params)
    raise TypeError(f"params must be a BalloonParams, a mapping or None, got {type(params).__name__}")


#: deepest start a state may have, as a fraction of its radius: the indentation ``r - y`` of the
#: Hertz law (Eq. 1) is small against ``r`` (in the paper's ranges the deepest contact of a
#: trajectory is about 0.1 r); a start at half the radius or deeper is outside the model
MAX_START_INDENTATION = 0.5


def as_state(state0: Any | None) -> np.ndarray:
    """Validate an initial state ``(y, ydot, r, rdot, phi)``; ``None`` gives the default start."""
    if state0 is None:
        return np.array(DEFAULT_STATE0, dtype=np.float64)
    if isinstance(state0, Mapping):
        unknown = set(state0) - set(STATE_NAMES)
        if unknown:
            raise ValueError(f"unknown state component(s) {sorted(unknown)}; expected {STATE_NAMES}")
        state0 = [state0.get(k, d) for k, d in zip(STATE_NAMES, DEFAULT_STATE0)]
    s = np.array(state0, dtype=np.float64).reshape(-1)
    if s.shape != (5,):
        raise ValueError(f"state0 must have 5 components {STATE_NAMES}, got {s.shape[0]}")
    if not np.all(np.isfinite(s)):
        raise ValueError(f"state0 must be finite, got {s.tolist()}")
    if s[2] <= 0:
        raise ValueError(f"state0 radius r must be > 0, got {s[2]!r}")
    if not 0.0 <= s[4] < 1.0:
        raise ValueError(f"state0 cis fraction phi must be in [0, 1), got {s[4]!r}")
    depth = s[2] - s[0]
    if depth > MAX_START_INDENTATION * s[2]:
        raise ValueError(
            f"state0 starts {depth:.4g} deep in the substrate (y = {float(s[0]):g}, r = {float(s[2]):g}); the Hertz "
            f"contact law holds for an indentation r - y small against the radius, and a start "
            f"may be at most {MAX_START_INDENTATION:g} r deep (y >= {1 - MAX_START_INDENTATION:g} r). "
            f"Start higher (the default y = {DEFAULT_STATE0[0]:g} is above contact)")
    return s


def as_real_array(x: Any, name: str = "action", allow_bool: bool = True) -> np.ndarray:
    """``x`` as a float64 array, refusing what would convert wrongly or cryptically: strings
    (``np.asarray("0.5", float)`` parses them), complex numbers (NumPy drops the imaginary part
    with only a warning) and other non-numbers; with ``allow_bool=False`` also booleans
    (``True`` is not the action 1 or the level 1)."""
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{name} must be numbers, got the string {x!r}")
    a = np.asarray(x)
    if not allow_bool and a.dtype.kind == "b":
        raise TypeError(f"{name} must be numbers, not booleans: got {x!r} (pass 1.0 or the "
                        f"integer level 1)")
    if a.dtype.kind not in "biuf":
        if a.dtype.kind == "O":
            try:  # a list of arrays or of Python numbers mixed with NumPy ones
                return as_real_array(a.astype(np.float64), name)
            except (TypeError, ValueError):
                pass
        what = {"c": "complex numbers", "U": "strings", "S": "bytes"}.get(a.dtype.kind, f"{a.dtype}")
        raise TypeError(f"{name} must be real numbers, got {what}: {x!r}")
    return a.astype(np.float64, copy=False)


def check_number(name: str, value: Any, *, integer: bool = False, low: float | None = None,
                 high: float | None = None, strict: bool = False) -> float | int:
    """``value`` as a float (an int with ``integer``), or an error that names ``name``: a
    ``TypeError`` for a non-number (``bool`` included), a ``ValueError`` for NaN, infinity or a
    value below ``low`` (at or below it with ``strict``) or above ``high``."""
    kinds = (int, np.integer) if integer else (int, float, np.integer, np.floating)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, kinds):
        raise TypeError(f"{name} must be {'an integer' if integer else 'a number'}, got {value!r}")
    x = int(value) if integer else float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if low is not None and (x <= low if strict else x < low):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {low:g}, got {value!r}")
    if high is not None and x > high:
        raise ValueError(f"{name} must be <= {high:g}, got {value!r}")
    return x


def check_levels(name: str, levels: Any) -> None:
    """``levels``: at least two distinct normalised actions in [-1, 1] (a ``ValueError`` naming
    ``name`` otherwise)."""
    if len(levels) < 2 or len(set(levels)) != len(levels):
        raise ValueError(f"{name} must be at least two distinct actions, got {levels!r}")
    for a in levels:
        check_number(name, a, low=-1.0, high=1.0)


def as_options(options: Any) -> dict[str, Any]:
    """Reset ``options`` as a new dict (``None`` is ``{}``); anything but a mapping is a
    ``TypeError`` (Gymnasium's ``reset(options=...)`` takes a dict)."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"reset options must be a dict such as {{'state': [...]}} or None, got "
                        f"{type(options).__name__}: {options!r}")
    return dict(options)


def equilibrium_radius(params: BalloonParams | None = None, phi: float = 0.0) -> float:
    """Radius of a balloon at rest with the cis fraction held at ``phi``.

    Setting ``r'' = 0`` in Eq. 16 with ``eps_L = -C0 phi`` gives
    ``n1 - P_ext r^3 - 2 V_L (r - 1 - eps_L)/(1 + eps_L) = 0``, whose left side decreases
    monotonically in ``r > 0``: exactly one positive root, found by bisection.
    """
    p = as_params(params)
    if not 0.0 <= phi < 1.0:
        raise ValueError(f"phi must be in [0, 1), got {phi!r}")
    eps = -p.C0 * phi
    f = lambda r: p.n1 - p.P_ext * r**3 - 2.0 * p.V_L * (r - 1.0 - eps) / (1.0 + eps)  # noqa: E731
    lo, hi = 1e-12, 1.0
    while f(hi) > 0:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def dark_equilibrium_radius(params: BalloonParams | None = None) -> float:
    """Radius at rest without light (phi = 0): the root of ``n1 - P_ext r^3 - 2 V_L (r - 1) = 0``."""
    return equilibrium_radius(params, 0.0)


_R_GAS = 8.314462618  # J/(mol K)


def from_si(
    *,
    r0: float,
    T0: float,
    m: float,
    E_hertz: float,
    beta: float,
    g: float = 9.81,
    E_eff: float,
    P_ext: float,
    n1: float,
    temperature: float,
    V_L: float,
    alpha: float,
    rho: float,
    eta0: float,
    intensity: float,
    r_p: float,
    C0: float,
) -> BalloonParams:
    """Convert physical (SI) quantities to the dimensionless set of Section 2.3.

    Parameters
    ----------
    r0 : stress-free radius of the balloon [m]
    T0 : thermal cis-to-trans relaxation time [s]
    m : mass of the balloon [kg]
    E_hertz : equivalent elastic modulus of the balloon-substrate Hertz contact [Pa]
    beta : air damping coefficient of the height [kg/s]
    g : gravitational acceleration [m/s^2]
    E_eff : effective modulus of the LCE membrane [Pa]
    P_ext : external pressure [Pa]
    n1 : amount of gas inside the balloon [mol]
    temperature : gas temperature T [K]
    V_L : volume of LCE material [m^3]
    alpha : damping coefficient of the radial motion [Pa s/m]
    rho : mass density of the LCE [kg/m^3]
    eta0 : light absorption coefficient [m^2/(W s)]
    intensity : light intensity I [W/m^2]
    r_p : painting radius [m]
    C0 : contraction coefficient [-]

    Returns
    -------
    BalloonParams
        ``E = E_hertz T0^2 r0/m``, ``beta = beta T0/m``, ``g = g T0^2/r0``,
        ``P_ext = P_ext/E_eff``, ``n1 = 3 n1 R T/(4 pi E_eff r0^3)``, ``V_L = V_L/(4 pi r0^3)``,
        ``alpha = alpha r0/(E_eff T0)``, ``rho_L = rho r0^2/(E_eff T0^2)``, ``I = eta0 T0 I``,
        ``R_p = r_p/r0``.
    """
    for name, v in dict(r0=r0, T0=T0, m=m, E_eff=E_eff, temperature=temperature).items():
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"from_si: {name} must be a finite positive number, got {v!r}")
    return BalloonParams(
        C0=C0,
        V_L=V_L / (4.0 * math.pi * r0**3),
        P_ext=P_ext / E_eff,
        beta=beta * T0 / m,
        n1=3.0 * n1 * _R_GAS * temperature / (4.0 * math.pi * E_eff * r0**3),
        rho_L=rho * r0**2 / (E_eff * T0**2),
        alpha=alpha * r0 / (E_eff * T0),
        E=E_hertz * T0**2 * r0 / m,
        g=g * T0**2 / r0,
        R_p=r_p / r0,
        I=eta0 * T0 * intensity,
    )
