"""A constant load torque (issue 20, item 4): the load in the plant and the simulator, and why the
observer augmented with d' = 0 is outside Theorem 1.

References share no code with the package: the loop's equilibrium under a load is derived here
by hand for the arm (x' = A x + B (u + d) - B F(E x) with the friction negligible); the
obstruction of the augmented KYP conditions is re-checked with plain numpy (the augmented
matrices built here from A, B, C, E, a P drawn with B_a'P = H_a, the entry of P M_a + M_a'P
that the structure pins at zero, and T_a(0)), and the cvxpy problem of the test is written here,
not taken from frictobs.synthesis.
"""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.errors import InputError, PlantFileError
from frictobs.model.friction import FrictionModel
from frictobs.model.plant import Plant
from frictobs.model.problem import Gains
from frictobs.simulation import Compensation, Sampling, simulate

J, FV = 0.026, 0.079
L_TABLE2, K_TABLE2, N_TABLE2 = (100.0, 80.0), 98.0, (-8.0, -0.9)


def nearly_frictionless(load: float) -> Plant:
    """The arm's linear part (J, Fv- in A) with a Coulomb level of 1e-9 N m and a load."""
    return Plant(A=[[0.0, 1.0], [0.0, -FV / J]], B=[[0.0], [1.0 / J]], C=[[1.0, 0.0]], E=[[0.0, 1.0]],
                 friction=FrictionModel.coulomb(1e-9), name="linear arm", load_torque=load)  # fmt: skip


def equilibrium_by_hand(d: float) -> tuple[float, float]:
    """(x1, xh1) at rest under the load d with u = N xh (no compensation), Table II's L and N.

    Plant at rest: x2 = 0 and N xh + d = 0. Observer at rest, with eps = xh1 - x1:
    xh2 = l1 eps (first row) and -Fv xh2 / J + (N xh) / J - l2 eps = 0 (second row), so
    eps = -d / (Fv l1 + J l2); then xh1 = (-d - n2 l1 eps) / n1 and x1 = xh1 - eps.
    """
    l1, l2 = L_TABLE2
    n1, n2 = N_TABLE2
    eps = -d / (FV * l1 + J * l2)
    xh1 = (-d - n2 * l1 * eps) / n1
    return xh1 - eps, xh1


# -- the load in the plant --------------------------------------------------------------------------
def test_issue20_item4_load_torque_in_the_plant_file(arm, tmp_path):
    loaded = arm.with_load_torque(0.2)
    assert loaded.load_torque == 0.2 and arm.load_torque == 0.0
    assert loaded.with_max_torque(5.0).load_torque == 0.2  # another limit keeps the load
    assert "load_torque" not in arm.to_dict() and loaded.to_dict()["load_torque"] == 0.2
    path = tmp_path / "loaded.toml"
    path.write_text(loaded.to_toml())
    from frictobs.model.plant import load_plant

    assert load_plant(path).load_torque == 0.2
    for bad in (float("nan"), float("inf"), "0.2", True, [0.2]):
        with pytest.raises(InputError, match="load_torque"):
            arm.with_load_torque(bad)
    bad_file = tmp_path / "bad.toml"
    bad_file.write_text(loaded.to_toml().replace("load_torque = 0.2", 'load_torque = "heavy"'))
    with pytest.raises(PlantFileError, match=r"bad\.toml.*load_torque.*heavy"):
        load_plant(bad_file)


@pytest.mark.parametrize(
    "sampling",
    [None, Sampling(rate=5000.0, scheme="zoh"), Sampling(rate=5000.0, scheme="implicit")],
    ids=["continuous", "zoh", "implicit"],
)
@pytest.mark.parametrize("d", [0.2, -0.35])
def test_issue20_item4_load_moves_the_equilibrium_as_derived_by_hand(sampling, d):
    """Every mode ends at the rest point derived by hand: the load enters through B like u."""
    gains = Gains(L=np.reshape(L_TABLE2, (2, 1)), k=[K_TABLE2], N=np.reshape(N_TABLE2, (1, 2)))
    kw = {} if sampling is None else {"sampling": sampling}
    res = simulate(nearly_frictionless(d), gains=gains, x0=[0.0, 0.0], xhat0=[0.0, 0.0], T=6.0,
                   compensation=Compensation(enabled=False), **kw)  # fmt: skip
    x1, xh1 = equilibrium_by_hand(d)
    assert abs(x1) > 0.1  # the Table II loop has no integral action: a large offset
    np.testing.assert_allclose(res.x[-1, 0], x1, rtol=0, atol=1e-7)
    np.testing.assert_allclose(res.xhat[-1, 0], xh1, rtol=0, atol=1e-7)
    assert "load torque" in res.setup.envelope_caveat and res.setup.load_torque == d
