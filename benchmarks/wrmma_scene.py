"""The WRMMA scene for benchmarks and tests: ``models/wrmma.py`` if present, else built here.

:func:`wrmma` takes the model's keyword parameters (SI units; ``f_ratio`` is
``f / f_n``). The fallback builder follows ``shared/docs/wrmma-model.md`` and
is only used in a checkout without ``models/wrmma.py``.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import nsdyn
from nsdyn.forces import RationalAttraction
from nsdyn.observables import Extremum, GapExtremum, ImpactCount, MeanVelocity, VelocityExtremum
from nsdyn.signals import Constant, SquareWave

MODEL = Path(__file__).resolve().parents[1] / "models" / "wrmma.py"


def _spec_build(
    B=5e-3,
    beta=10.0,
    Fc=1e-4,
    phi=0.0,
    mu=0.5,
    eps=0.5,
    p=5e-11,
    k=2.0,
    c=1e-6,
    m=8.6775e-9,
    g0=15e-6,
    L=150e-6,
    H=50e-6,
    q1=43.1e-6,
    q2=201e-12,
    g=9.81,
    tethered=False,
    f_ratio=1.0,
):
    f = f_ratio * math.sqrt(k / m) / (2.0 * math.pi)
    b = nsdyn.SceneBuilder("wrmma-spec")
    b.parameters = dict(
        B=B,
        beta=beta,
        Fc=Fc,
        phi=phi,
        mu=mu,
        eps=eps,
        p=p,
        k=k,
        c=c,
        m=m,
        g0=g0,
        L=L,
        H=H,
        q1=q1,
        q2=q2,
        g=g,
        tethered=tethered,
        f=f,
    )
    b.period = 1.0 / f
    if tethered:
        b.point_mass("hammer", mass=m, x="x2")
        hammer = b.linear_gap("hammer", {"x2": 1.0}, constant=-L)
    else:
        b.point_mass("body", mass=m, x="x1", y="y1")
        b.point_mass("hammer", mass=m, x="x2")
        floor = b.linear_gap("floor", {"y1": 1.0}, constant=-H / 2, tangent={"x1": 1.0})
        hammer = b.linear_gap("hammer", {"x2": 1.0, "x1": -1.0}, constant=-L)
        nf = Constant(beta * m * g)
        if Fc > 0:
            nf = nf + SquareWave(Fc, f, phi)
        b.bilateral("floor", floor, friction=mu, normal_force=nf)
        b.constant_force("weight", {"y1": -beta * m * g})
        if Fc > 0:
            b.signal_force("clamping", {"y1": -Fc}, SquareWave(1.0, f, phi))
    b.unilateral("hammer", hammer, restitution=eps)
    b.spring("spring", hammer, stiffness=k, rest=g0)
    b.damper("damper", hammer, damping=c)
    b.gap_force("magnet", hammer, RationalAttraction(p * B * B, q1, q2), SquareWave(1.0, f, 0.0))
    b.initial(q={"x2": L + g0} if tethered else {"x1": 0.0, "y1": H / 2, "x2": L + g0})
    if not tethered:
        b.observable(MeanVelocity("v_robot", "x1"))
    b.observable(GapExtremum("gap_min", "hammer", Extremum.MIN))
    b.observable(GapExtremum("gap_max", "hammer", Extremum.MAX))
    b.observable(ImpactCount("impacts", "hammer"))
    b.observable(VelocityExtremum("v_hammer_max", "x2", Extremum.MAX_ABS))
    scene = b.build()
    return scene


@functools.lru_cache(maxsize=1)
def _model():
    from nsdyn.modelfile import load_model

    return load_model(str(MODEL))


def wrmma(**parameters) -> nsdyn.Scene:
    """The WRMMA scene with the given parameters."""
    if MODEL.is_file():
        return _model().build(**parameters)
    return _spec_build(**parameters)
