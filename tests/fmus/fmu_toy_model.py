"""A small Model subclass (mass-damper with a speed loop and held, seeded noise) and its FMU
adapter, used to test the generic FMU machinery independently of the six real components.

    m dv/dt = F - b v,   dx/dt = v,   F = s * (F_cmd + Kp_v (v_ref - v) + n_k)

with s = -1 if ``invert`` else 1, and n_k ~ N(0, sigma^2) drawn every 1 ms (a discrete state).
The output ``force`` depends directly on both inputs; ``pos`` and ``vel`` on none.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadsim.components.base import Model, Port
from quadsim.components.units import ParameterError, choice, si, switch
from quadsim.fmus._interface import ComponentSlave

MAX_DAMPING = 100.0  # N.s/m, an arbitrary limit to exercise validate_params
NOISE_PERIOD = 1e-3  # s


@dataclass(frozen=True)
class ToyParams:
    mass: float = si(2.0, "kg", "moving mass", positive=True)
    b: float = si(0.5, "N.s/m", "viscous damping", nonnegative=True)
    Kp_v: float = si(3.0, "N.s/m", "speed-loop gain")
    sigma: float = si(0.0, "N", "force noise standard deviation", nonnegative=True)
    seed: int = choice(7, "noise seed", {})
    invert: bool = switch(False, "flip the sign of the force")


class Toy(Model):
    """Mass-damper with a speed loop and sampled noise (test model)."""

    Params = ToyParams
    inputs = (Port("F_cmd", "N", "force command", 1.5),
              Port("v_ref", "m/s", "speed set-point", 0.25))
    outputs = (Port("pos", "m", "position"), Port("vel", "m/s", "speed"),
               Port("force", "N", "applied force"))
    state_names = ("x", "v")
    state_units = ("m", "m/s")
    discrete_names = ("noise",)
    discrete_units = ("N",)
    sample_period = NOISE_PERIOD
    max_substep = 2.5e-4
    feedthrough = {"pos": (), "vel": (), "force": ("F_cmd", "v_ref")}

    def validate_params(self, p: ToyParams) -> None:
        if p.b > MAX_DAMPING:
            raise ParameterError(f"{self.name}: parameter b = {p.b!r} must be <= {MAX_DAMPING}")

    def reset(self, t0: float = 0.0) -> None:
        self.rng = np.random.default_rng(self.p.seed)
        super().reset(t0)

    def _force(self, v: float, d: list, u) -> float:
        p = self.p
        f = u[0] + p.Kp_v * (u[1] - v) + d[0]
        return -f if p.invert else f

    def derivatives(self, t, x, d, u):
        p = self.p
        return [x[1], (self._force(x[1], d, u) - p.b * x[1]) / p.mass]

    def update(self, t, x, d, u):
        return [self.p.sigma * float(self.rng.standard_normal()) if self.p.sigma > 0 else 0.0]

    def output(self, t, x, d, u):
        return (x[0], x[1], self._force(x[1], d, u))


class ToySlave(ComponentSlave):
    model_class = Toy
