import math
import pickle

import numpy as np
import pytest

from lce_jump_env import BalloonParams, from_si
from lce_jump_env.params import (DEFAULT_STATE0, PARAM_NAMES, as_params, as_state,
                                 dark_equilibrium_radius)

pytestmark = pytest.mark.nojit

BASE = dict(C0=0.4, V_L=0.8, P_ext=0.3, beta=0.05, n1=0.6, rho_L=1.0, alpha=0.1, E=10000.0,
            g=0.8, R_p=1.2, I=0.5)


def test_defaults_are_the_section4_base():
    assert BalloonParams()._asdict() == BASE
    assert PARAM_NAMES == tuple(BASE)


def test_override_replace_and_coercion():
    p = BalloonParams(I=0.51, E=20000)
    assert p.I == 0.51 and p.E == 20000.0 and isinstance(p.E, float)
    q = p.replace(C0=0.39)
    assert q.C0 == 0.39 and q.I == 0.51 and p.C0 == 0.4
    assert p._replace(I=0.47).I == 0.47
    assert BalloonParams(0.3).C0 == 0.3


@pytest.mark.parametrize("field,value", [
    ("E", 0.0), ("E", -1.0), ("V_L", 0.0), ("rho_L", -1.0), ("C0", 1.0), ("C0", -0.1),
    ("I", -0.01), ("R_p", 0.0), ("beta", -0.1), ("alpha", -1e-3), ("g", 0.0), ("n1", 0.0),
    ("P_ext", -0.1), ("I", math.nan), ("E", math.inf),
])
def test_nonphysical_values_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"BalloonParams.{field}"):
        BalloonParams(**{field: value})


def test_unknown_and_bad_types():
    with pytest.raises(TypeError, match="unknown BalloonParams field.*'I0'"):
        BalloonParams(I0=0.5)
    with pytest.raises(TypeError, match="real number"):
        BalloonParams(I="0.5")
    with pytest.raises(TypeError, match="real number"):
        BalloonParams(I=True)
    with pytest.raises(TypeError, match="multiple values"):
        BalloonParams(0.3, C0=0.2)
    with pytest.raises(ValueError, match="BalloonParams.E"):
        BalloonParams().replace(E=-5)


def test_immutable_hashable_picklable():
    p = BalloonParams(I=0.51)
    with pytest.raises(AttributeError):
        p.I = 0.3
    assert hash(p) == hash(BalloonParams(I=0.51))
    assert pickle.loads(pickle.dumps(p)) == p
    assert p.as_array().dtype == np.float64 and p.as_array()[-1] == 0.51


def test_as_params_and_as_state():
    assert as_params(None) == BalloonParams()
    assert as_params({"I": 0.47}).I == 0.47
    with pytest.raises(TypeError):
        as_params(3.0)
    assert np.array_equal(as_state(None), DEFAULT_STATE0)
    assert as_state({"y": 2.0})[0] == 2.0
    for bad, msg in [((1, 2, 3), "5 components"), ((1.5, 0, 0.0, 0, 0), "radius"),
                     ((1.5, 0, 1, 0, 1.0), "phi"), ((np.nan, 0, 1, 0, 0), "finite"),
                     ({"z": 1.0}, "unknown state")]:
        with pytest.raises(ValueError, match=msg):
            as_state(bad)


def test_dark_equilibrium_radius_solves_eq16():
    p = BalloonParams()
    r = dark_equilibrium_radius(p)
    assert 1.11 < r < 1.12 < p.R_p
    rddot = p.n1 / (p.rho_L * p.V_L * r) - p.P_ext * r**2 / (p.rho_L * p.V_L) - 2 * (r - 1) / (r * p.rho_L)
    assert abs(rddot) < 1e-12


def test_from_si_follows_section_2_3():
    # choose SI values that make every dimensionless group easy to check by hand
    r0, T0, m, E_eff = 0.01, 2.0, 0.001, 1.0e5
    p = from_si(r0=r0, T0=T0, m=m, E_hertz=1.0, beta=2e-5, g=9.81, E_eff=E_eff, P_ext=3e4,
                n1=1e-6, temperature=300.0, V_L=4 * math.pi * r0**3 * 0.8, alpha=2e7,
                rho=1e9 * 0.5, eta0=0.25, intensity=1.0, r_p=0.012, C0=0.4)
    assert p.E == pytest.approx(1.0 * T0**2 * r0 / m)
    assert p.beta == pytest.approx(2e-5 * T0 / m)
    assert p.g == pytest.approx(9.81 * T0**2 / r0)
    assert p.P_ext == pytest.approx(0.3)
    assert p.V_L == pytest.approx(0.8)
    assert p.n1 == pytest.approx(3 * 1e-6 * 8.314462618 * 300 / (4 * math.pi * E_eff * r0**3))
    assert p.alpha == pytest.approx(2e7 * r0 / (E_eff * T0))
    assert p.rho_L == pytest.approx(5e8 * r0**2 / (E_eff * T0**2))
    assert p.I == pytest.approx(0.5) and p.R_p == pytest.approx(1.2) and p.C0 == 0.4
    with pytest.raises(ValueError, match="r0"):
        from_si(r0=-1.0, T0=T0, m=m, E_hertz=1.0, beta=0.0, E_eff=E_eff, P_ext=0.0, n1=1e-6,
                temperature=300.0, V_L=1e-9, alpha=0.0, rho=1.0, eta0=1.0, intensity=1.0,
                r_p=0.01, C0=0.4)
