"""The woodpecker toy: a planar, three-degree-of-freedom, small-angle model.

A sleeve (mass ``mM``, inertia ``JM``) with a bore slightly wider than the pole
carries, through a torsional spring ``c_phi`` at the joint G, the woodpecker
body (mass ``mS``, inertia ``JS``). Coordinates ``q = (y, phiM, phiS)``: the
sleeve's height [m], the sleeve's tilt [rad] and the body's rotation [rad].
Three unilateral contacts with the pole, each with Newton restitution and
Coulomb friction along the pole: the beak (1), the lower (2) and the upper (3)
bore edge. Gaps and directions are linearised (Leine, Glocker & van Campen,
DETC 2001; the data set of Glocker 1995 and Pfeiffer & Glocker 1996).

Parameters (SI units)
---------------------
mM : float
    Sleeve mass [kg].
JM : float
    Sleeve moment of inertia about M [kg m^2].
mS : float
    Woodpecker mass [kg].
JS : float
    Woodpecker moment of inertia about S [kg m^2].
g : float
    Gravitational acceleration [m/s^2].
c_phi : float
    Torsional spring stiffness [N m/rad].
r0 : float
    Pole radius [m].
rM : float
    Bore half-width [m].
hM : float
    Bore half-height [m].
lM : float
    Distance from M to the joint G [m].
lG : float
    Distance from G to the body's centre of mass S [m].
hS : float
    Distance from S to the beak line [m].
lS : float
    Distance from the beak tip to P along the beak line [m].
mu : float
    Friction coefficient of the three contacts [-].
eps_beak : float
    Normal restitution of the beak [-].
eps_sleeve : float
    Normal restitution of the bore edges [-].
"""

from __future__ import annotations

import numpy as np

import nsdyn

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-4


def build(
    mM: float = 0.0003,
    JM: float = 5.0e-9,
    mS: float = 0.0045,
    JS: float = 7.0e-7,
    g: float = 9.81,
    c_phi: float = 0.0056,
    r0: float = 0.0025,
    rM: float = 0.0031,
    hM: float = 0.0058,
    lM: float = 0.010,
    lG: float = 0.015,
    hS: float = 0.020,
    lS: float = 0.0201,
    mu: float = 0.3,
    eps_beak: float = 0.5,
    eps_sleeve: float = 0.0,
) -> nsdyn.Scene:
    """The woodpecker toy at its standard initial state (sliding down on contact 2)."""
    b = nsdyn.SceneBuilder("woodpecker")
    b.parameters = {k: v for k, v in locals().items() if k != "b"}
    M = np.array(
        [
            [mM + mS, mS * lM, mS * lG],
            [mS * lM, JM + mS * lM**2, mS * lM * lG],
            [mS * lG, mS * lM * lG, JS + mS * lG**2],
        ]
    )
    b.coordinates(["y", "phiM", "phiS"], M)
    # gravity (-dV/dq of the linearised potential) and the torsional spring on phiS - phiM
    b.constant_force("gravity", {"y": -(mM + mS) * g, "phiM": -mS * g * lM, "phiS": -mS * g * lG})
    spring = b.linear_gap("spring", {"phiS": 1.0, "phiM": -1.0})
    b.spring("torsional spring", spring, stiffness=c_phi, rest=0.0)
    beak = b.linear_gap(
        "beak", {"phiS": -hS}, lM + lG - lS - r0, tangent={"y": 1.0, "phiM": lM, "phiS": lG - lS}
    )
    lower = b.linear_gap("lower edge", {"phiM": hM}, rM - r0, tangent={"y": 1.0, "phiM": rM})
    upper = b.linear_gap("upper edge", {"phiM": -hM}, rM - r0, tangent={"y": 1.0, "phiM": rM})
    b.unilateral("beak", beak, restitution=eps_beak, friction=mu)
    b.unilateral("lower edge", lower, restitution=eps_sleeve, friction=mu)
    b.unilateral("upper edge", upper, restitution=eps_sleeve, friction=mu)
    b.initial(q={"y": 0.0, "phiM": -0.1036, "phiS": -0.2788}, u={"y": -0.3411, "phiM": 0.0, "phiS": -7.4583})
    return b.build()
