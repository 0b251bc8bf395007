"""pneumanip._roots.brentq against its oracle, scipy.optimize.brentq: the same root to the last bit."""

import math

import pytest
from scipy.optimize import brentq as scipy_brentq

from pneumanip._roots import brentq

CASES = [
    (lambda x: x * x - 2.0, 0.0, 2.0, {}),
    (lambda x: math.cos(x) - x, 0.0, 1.0, {"xtol": 1e-15, "rtol": 1e-15}),
    (lambda x: math.exp(x) - 10.0, -5.0, 5.0, {"xtol": 1e-6}),
    (lambda x: (x - 0.3) * (x * x + 1.0), -1.0, 1.0, {}),
    (lambda x: math.tanh(50.0 * (x - 0.7)), 0.0, 1.0, {"xtol": 1e-14}),
    (lambda x: math.log(x) + x, 1e-9, 2.0, {"xtol": 1e-12}),
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_brentq_is_scipys_to_the_last_bit(case):
    f, a, b, kw = CASES[case]
    assert brentq(f, a, b, **kw) == scipy_brentq(f, a, b, **kw)


def _unit_flow(p_u, p_d, b):
    from pneumanip.actuators import orifice

    return orifice.RHO_ISO6358 * p_u * orifice.iso_psi.py_func(p_d / p_u, b, 0.5, orifice.R_LAMINAR)[0]


def test_the_valve_leak_and_line_roots_are_scipys():
    from pneumanip.actuators import orifice, tubes

    for leak in (0.5, 1.0, 10.0):
        for b in (0.2, 0.3, 0.45):
            got = orifice.leak_conductance(leak, 7e5, b, 0.5, orifice.R_LAMINAR)
            p_star = scipy_brentq(lambda p, b=b: _unit_flow(7e5, p, b) - _unit_flow(p, orifice.P_ATM, b),
                                  orifice.P_ATM * (1 + 1e-9), 7e5 * (1 - 1e-9), xtol=1e-6)
            assert got == leak / 60e3 * orifice.REFERENCE_DENSITY["DIN 1343"] / (2.0 * _unit_flow(7e5, p_star, b))
    for fld in (0.1, 3.0, 200.0):
        lo = 0.5 / math.sqrt(1.4 * (fld + 1.0))
        want = scipy_brentq(lambda M, fld=fld: tubes.fanno_parameter(M, 1.4) - fld, lo, 1.0, xtol=1e-15, rtol=1e-15)
        assert tubes.fanno_entry_mach(fld, 1.4) == want


def test_brentq_refuses_a_bracket_without_a_sign_change():
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
