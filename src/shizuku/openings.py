"""The run's side of inlets and outlets (inflow.py has their geometry): which particles the inlets
hold, where a step leaves them, the layers to add and the particles to take out.

The run calls :meth:`Openings.held` before a step and :meth:`Openings.after_step` once the step
is accepted; the latter returns the rows to remove and the block to append, which the run applies
(the particle arrays grow and shrink during the run, and the neighbour lists are built again).
The counters live in :class:`runstate.RunStats` (checkpointed): layers made per inlet, the mass
released and taken out, the next particle id.
"""

from __future__ import annotations

import numpy as np

from . import geometry, inflow
from .state import LIQUID, WALL, ParticleState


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
        stats.inlet_closed = [False] * len(self.inlets)
        stats.next_id = int(n)

    def held(self, s: ParticleState, stats) -> list[np.ndarray]:
        """Rows of ``s`` each open inlet holds (its buffer), one array per inlet."""
        return [i.held(s.x, s.phase) if not stats.inlet_closed[k] else np.zeros(0, np.int64)
                for k, i in enumerate(self.inlets)]

    def free_mass(self, s: ParticleState, stats) -> float:
        """Mass of the liquid and solid [kg], the inlets' buffers left out."""
        m = float(s.m[s.phase != WALL].sum())
        for rows in self.held(s, stats):
            m -= float(s.m[rows].sum())
        return m

    def after_step(self, s: ParticleState, held: list, x_before: np.ndarray, t0: float, t1: float,
                   stats, interval) -> tuple[np.ndarray | None, ParticleState | None]:
        """Put the held particles where the inflow takes them from ``t0`` to ``t1``, count those
        that cross their opening, and return (rows to remove or None, a block to append or None):
        the buffers of inlets that close at ``t1``, the liquid inside an outlet, the new layers."""
        for k, (inlet, rows) in enumerate(zip(self.inlets, held)):
            if rows.size == 0:
                continue
            s.x[rows] = x_before[rows] + inlet.n * (inlet.speed * (inlet.tau(t1) - inlet.tau(t0)))
            s.v[rows] = inlet.velocity(t1)
            s.phase[rows] = LIQUID
            for name, value in self._held_values[k].items():
                getattr(s, name)[rows] = value
            crossed = rows[(s.x[rows] - inlet.c) @ inlet.n >= 0.0]
            m = float(s.m[crossed].sum())
            stats.inlet_mass += m
            interval.inlet_mass += m
        remove = np.zeros(s.n, bool)
        blocks = []
        for k, inlet in enumerate(self.inlets):
            if stats.inlet_closed[k]:
                continue
            if t1 >= inlet.stop:
                remove[inlet.held(s.x, s.phase)] = True   # the inlet closes: its buffer goes
                stats.inlet_closed[k] = True
                continue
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
            stats.outlet_mass += float(s.m[out].sum())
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
