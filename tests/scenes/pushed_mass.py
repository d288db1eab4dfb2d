"""A mass on a belt with static friction, held by a spring, optionally pushed by a sine (for sweeps).

Parameters: a [N] push amplitude, v [m/s] belt velocity.
"""
import nsdyn
from nsdyn.observables import MeanVelocity


def build(a: float = 0.0, v: float = 0.1):
    b = nsdyn.SceneBuilder("pushed mass")
    mass = b.point_mass("mass", mass=1.0, x="x", y="y")
    b.unilateral("belt", b.gap("belt", b.fixed_point(), mass.point()), friction=0.3, static_friction=0.4,
                 surface_velocity=v)
    b.spring("spring", b.gap("spring", b.fixed_point(), mass.point(), normal=(1.0, 0.0)), stiffness=100.0)
    b.constant_force("gravity", {"y": -9.81})
    b.signal_force("push", {"x": a}, nsdyn.Sine(1.0, 2.0))
    b.period = 0.5
    b.observable(MeanVelocity("v", "x"))
    return b.build()
