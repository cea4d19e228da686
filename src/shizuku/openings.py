"""The run's side of inlets and outlets (inflow.py has their geometry): which particles the inlets
hold, where a step leaves them, the layers to add and the particles to take out.

The run calls :meth:`Openings.held` before a step and :meth:`Openings.after_step` once the step
is accepted; the latter returns the rows to remove and the block to append, which the run applies
(the particle arrays grow and shrink during the run, and the neighbour lists are built again).
The counters live in :class:`runstate.RunStats` (checkpointed): layers made per inlet, the mass
released and taken out, the next particle id.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from . import geometry, inflow
from .state import LIQUID, WALL, ParticleState


def exact_mass(m: np.ndarray) -> Fraction:
    """The exact sum of the masses ``m`` [kg] as a fraction (each float is a dyadic rational; the
    particles share a few distinct masses, so this is one product per distinct value): the mass
    balance in ``mass_change`` is then exact, not rounded."""
    values, counts = np.unique(m, return_counts=True)
    return sum((Fraction(float(v)) * int(c) for v, c in zip(values, counts)), Fraction(0))


class Openings:
    """The case's inlets and outlets and what they need from step to step."""

    def __init__(self, cfg):
        self.cfg = cfg
        self.inlets = inflow.make(cfg)
        self.outlets = list(cfg.outlet)
        self.rho0 = cfg.fluid.density
        # each inlet's held values: temperature, enthalpy, conductivity, specific heat
        self._held_values = []
        for inlet in self.inlets:
            one = geometry.inlet_block(cfg, inlet, [(0, inlet.c[None, :])], 0.0)
            self._held_values.append({k: getattr(one, k)[0] for k in ("T", "enthalpy", "k", "cp")})

    def __bool__(self) -> bool:
        return bool(self.inlets or self.outlets)

    def start(self, stats, n: int) -> None:
        """The counters of a new run whose initial state has ``n`` particles (the buffers made)."""
        stats.inlet_layers = [i.layers for i in self.inlets]
        stats.next_id = int(n)

    def held(self, s: ParticleState) -> list[np.ndarray]:
        """Rows of ``s`` each inlet holds, one array per inlet: its buffer (held = k) and the
        liquid that has flowed back into the buffer's space, which is flagged held = -2 - k (carried
        out again, not counted as inflow again)."""
        out = []
        for k, inlet in enumerate(self.inlets):
            back = inlet.behind(s.x, s.phase)
            back = back[s.held[back] == -1]
            s.held[back] = -2 - k
            out.append(np.flatnonzero((s.held == k) | (s.held == -2 - k)))
        return out

    @staticmethod
    def free_mass(s: ParticleState) -> Fraction:
        """Mass of the liquid and solid [kg], exact, the inlets' buffers left out."""
        return exact_mass(s.m[(s.phase != WALL) & (s.held < 0)])   # (held = -2 - k: liquid that is here)

    def hold(self, s: ParticleState, held: list, x_before: np.ndarray, t0: float, t1: float) -> None:
        """Put the held particles (rows ``held``, found before the step) where the inflow takes
        them from ``t0`` to ``t1``, with its velocity and temperature; before the step's checks."""
        for k, (inlet, rows) in enumerate(zip(self.inlets, held)):
            if rows.size == 0:
                continue
            s.x[rows] = x_before[rows] + inlet.n * (inlet.speed * (inlet.tau(t1) - inlet.tau(t0)))
            s.v[rows] = inlet.velocity(t1)
            s.phase[rows] = LIQUID
            for name, value in self._held_values[k].items():
                getattr(s, name)[rows] = value

    def after_step(self, s: ParticleState, t1: float, stats, interval) -> tuple[np.ndarray | None,
                                                                                 ParticleState | None]:
        """Once a step is accepted: release the held particles that have crossed their opening
        (counted), and return (rows to remove or None, a block to append or None): the liquid
        inside an outlet, the new layers (none after an inlet's stop_time: its buffer then stays,
        held at rest, a closed valve)."""
        for k, inlet in enumerate(self.inlets):
            again = np.flatnonzero(s.held == -2 - k)
            s.held[again[(s.x[again] - inlet.c) @ inlet.n >= 0.0]] = -1
            rows = np.flatnonzero(s.held == k)
            crossed = rows[(s.x[rows] - inlet.c) @ inlet.n >= 0.0]
            if crossed.size == 0:
                continue
            s.held[crossed] = -1
            m = exact_mass(s.m[crossed])
            stats.inlet_mass_exact = str(Fraction(stats.inlet_mass_exact) + m)
            interval.inlet_mass += float(m)
        remove = np.zeros(s.n, bool)
        blocks = []
        for k, inlet in enumerate(self.inlets):
            due = inflow.due_layers(inlet, stats.inlet_layers[k], t1)
            if due:
                blk = geometry.inlet_block(self.cfg, inlet, due, t1)
                blk.id = stats.next_id + np.arange(blk.n, dtype=np.int64)
                stats.next_id += blk.n
                stats.inlet_layers[k] += len(due)
                blocks.append(blk)
        out = inflow.in_outlets(self.outlets, s.x, s.phase)
        if out.size:
            remove[out] = True
            stats.outlet_mass_exact = str(Fraction(stats.outlet_mass_exact) + exact_mass(s.m[out]))
            stats.outlet_particles += int(out.size)
        return (remove if remove.any() else None), (ParticleState.concatenate(blocks) if blocks else None)

    # -- what is reported ---------------------------------------------------------------------
    def nominal_mass(self, t: float) -> float:
        """rho0 U A tau(t) summed over the inlets [kg]."""
        return sum(i.nominal_mass(self.rho0, t) for i in self.inlets)

    def row(self, t: float, stats, interval) -> dict:
        """The diagnostics columns: the mass released so far and its nominal rho0 U A tau, the mass
        flow over the row's interval and its nominal, the mass taken out by the outlets."""
        span = t - interval.start
        return {"inlet_mass": stats.inlet_mass, "inlet_mass_nominal": self.nominal_mass(t),
                "inlet_mass_flow": interval.inlet_mass / span if span > 0 else 0.0,
                "inlet_mass_flow_nominal": ((self.nominal_mass(t) - self.nominal_mass(interval.start)) / span
                                            if span > 0 else 0.0),
                "outlet_mass": stats.outlet_mass}

    def summary(self, t: float, stats) -> dict:
        nominal = self.nominal_mass(t)
        return {"inlet_mass": stats.inlet_mass, "inlet_mass_nominal": nominal,
                "inlet_mass_error": (stats.inlet_mass - nominal) / nominal if nominal > 0 else None,
                "outlet_mass": stats.outlet_mass, "particles_outlet": int(stats.outlet_particles)}
