"""The result of a modal contact computation: force histories, episodes, balances."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..loads import ForceHistories

__all__ = ["Episode", "ContactResult"]


@dataclass(frozen=True)
class Episode:
    """One contact episode: from first touch to last separation.

    Attributes
    ----------
    t_start, t_end : float
        First and last time of positive force, s.
    impulse : float
        ``int sum(lam) dt`` over the episode, N s (along the wall normal).
    peak_force : float
        Largest total normal force, N (on a flat contact this oscillates with
        a spurious constrained mode of the truncated model: prefer impulse,
        duration and mean force).
    com_velocity : ndarray, shape (3,)
        Centre-of-mass velocity after the episode, m/s.
    angular_velocity : ndarray, shape (3,)
        Rigid angular velocity after the episode (linearised rotation), rad/s.
    """

    t_start: float
    t_end: float
    impulse: float
    peak_force: float
    com_velocity: np.ndarray
    angular_velocity: np.ndarray

    @property
    def duration(self) -> float:
        """``t_end - t_start``, s."""
        return self.t_end - self.t_start

    def to_dict(self) -> dict:
        """JSON-ready: ``t_start``, ``t_end``, ``duration`` (s), ``impulse`` (N s),
        ``peak_force`` (N), ``com_velocity`` (m/s), ``angular_velocity`` (rad/s)."""
        return dict(t_start=self.t_start, t_end=self.t_end, duration=self.duration,
                    impulse=self.impulse, peak_force=self.peak_force,
                    com_velocity=[float(x) for x in self.com_velocity],
                    angular_velocity=[float(x) for x in self.angular_velocity])


@dataclass(frozen=True, eq=False)
class ContactResult:
    """A collision with a rigid wall, solved through the modal basis.

    The force is piecewise linear on the contact grid; `load` feeds it to
    `modal_response` / `observe` with ``v0=result.v0`` (and ``model=``), so
    every output at any time comes from the closed form.

    Attributes
    ----------
    wall : RigidWall
    nodes : ndarray of int, shape (n_c,)
        Candidate nodes.
    t : ndarray, shape (K,)
        Contact grid times, s (all episodes; the force is zero between them).
    force : ndarray, shape (n_c, K)
        Normal force on each candidate node, N (>= 0).
    load : ForceHistories
        The force as a load (unit normals at the candidate nodes' DOFs).
    v0 : ndarray, shape (n_dofs,)
        Initial velocity ``-speed * normal``, m/s (with a general start, the
        nodal velocity of `qd_init`).
    q_init, qd_init : ndarray, shape (n_rigid + n,)
        The modal state at t = 0 (zero and the projection of `v0` for the
        approach; feed them to `modal_response` with `load`).
    offset : float
        The wall plane ``normal . x = offset``, m.
    episodes : tuple of Episode
    energy_before, energy_after : float
        Kinetic energy of the approach and total energy after the last
        separation (every mode of the basis, from the closed form), J.
    work : float
        ``energy_after - energy_before``: the work the wall did, J (a rigid
        wall does none).
    max_penetration : float
        Largest penetration of a candidate at the grid times, m.
    max_penetration_mid : float
        Largest penetration at the mid-step times, m.
    stability : float
        The a-priori stability number (spectral radius of ``D^-1 Wc
        diag(alpha) Wc^T``; below `tolerances.CONTACT_STABILITY_LIMIT`).
    dt : float
        Contact step h, s.
    n_modes_contact : int
        Elastic modes kept dynamic in the contact step.
    residual_size : float
        Largest eigenvalue of the residual flexibility R, m/N.
    residual_flexibility : ndarray, shape (n_c, n_c)
        R at the candidates, m/N. The modal response to `load` leaves out
        the quasi-static displacement ``R lam(t)`` of the omitted modes at the
        candidates while the force acts (zero after each separation); the
        contact gap is ``g0 + normal . u + R lam``.
    energy_history : dict of ndarray
        On the contact grid: ``t`` (s), ``rigid_translation``,
        ``rigid_rotation``, ``elastic`` (dynamic modes plus ``1/2 lam^T R
        lam``), J.
    info : dict
        Timings (s), candidate widening steps, notes.
    """

    wall: object
    nodes: np.ndarray
    t: np.ndarray
    force: np.ndarray
    load: ForceHistories
    v0: np.ndarray
    episodes: tuple
    energy_before: float
    energy_after: float
    work: float
    max_penetration: float
    max_penetration_mid: float
    stability: float
    dt: float
    n_modes_contact: int
    residual_size: float
    residual_flexibility: np.ndarray
    energy_history: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    q_init: np.ndarray = None
    qd_init: np.ndarray = None
    offset: float = None

    @property
    def total_force(self) -> np.ndarray:
        """Total normal force on the grid, shape (K,), N."""
        return self.force.sum(axis=0)

    @property
    def rebound_velocity(self) -> np.ndarray:
        """Centre-of-mass velocity after the last episode, shape (3,), m/s."""
        return self.episodes[-1].com_velocity if self.episodes else -self.wall.speed * \
            np.asarray(self.wall.normal)

    @property
    def t_last_separation(self) -> float:
        """End of the last episode, s (0 without contact)."""
        return self.episodes[-1].t_end if self.episodes else 0.0

    @property
    def impulse(self) -> float:
        """Total impulse along the normal, N s."""
        return float(sum(e.impulse for e in self.episodes))

    def to_dict(self) -> dict:
        """JSON-ready summary (SI units): episodes, energies (J), work (J), penetrations
        (m), rebound velocity (m/s), stability, dt (s), n_modes_contact, n_candidates."""
        return dict(model="contact", episodes=[e.to_dict() for e in self.episodes],
                    energy_before_J=self.energy_before, energy_after_J=self.energy_after,
                    work_J=self.work, max_penetration_m=max(self.max_penetration,
                                                            self.max_penetration_mid),
                    rebound_velocity=[float(x) for x in self.rebound_velocity],
                    impulse=self.impulse, stability=self.stability, dt=self.dt,
                    n_modes_contact=self.n_modes_contact, n_candidates=int(self.nodes.size),
                    residual_size=self.residual_size)
