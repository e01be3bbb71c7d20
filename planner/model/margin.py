"""The tracking margin ``E`` of the certificate (docs/model.md §3.7).

The executor's certificate is about the *simulated* flight (``x += v dt`` exactly). A real
vehicle flies that flight as its reference, with some tracking error. If every vehicle stays
within ``E`` metres of its reference at every instant, two vehicles whose references are at
least ``d_safe + 2E`` apart are at least ``d_safe`` apart (triangle inequality), and a vehicle
whose reference is at least ``ground_clearance + E`` high is at least ``ground_clearance``
high. So the certificate with the margin keeps, in the simulated flight,

- ``separation = d_safe + 2E`` between every pair (the safety filter's distance, the pair
  tally's violation threshold, the least distance of sampled starts);
- ``clearance = ground_clearance + E`` above the ground (the filter's ground constraint, the
  ground-contact audit, the least altitude of starts and slots).

``E`` is ``Scenario.tracking_margin`` when given, else the vehicle profile's
``VehicleProfile.tracking_margin`` (0 for the paper's point mass: with ``E = 0`` both distances
are the unmargined ones exactly, ``d + 2 * 0.0 == d``, so every number is what it was).

Slots. The barrier's slots are at least ``2 R_s`` apart (the coverage disks of radius ``R_s``
may not overlap, so no layout packs them closer, and a spacing wider than ``2 R_s`` would
change what the layouts optimise). UAVs at rest on two slots are their distance apart, and
the filter keeps braking corridors ``separation + FILTER_MARGIN_M`` apart, so with ``E > 0``
a scenario needs ``2 R_s >= d_safe + 2E +`` :data:`SLOT_SLACK_M`: otherwise it is refused
(raise ``safety_radius`` or lower ``E``). The same holds for ``min_altitude`` (slots may lie
there) against ``clearance``, and for the start box's top against ``clearance``; sampled
starts are drawn from the start box with its floor raised to ``clearance`` (unchanged when
``E = 0``, since the box's floor is already at or above ``ground_clearance``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from planner.model import checks
from planner.model.admissible import COORD_MAX_M
from planner.model.vehicle import VehicleProfile

__all__ = ["TrackingMargin", "check_margin", "check_scenario", "pad_contact_scenario",
           "rederived", "SLOT_SLACK_M"]

#: [m] ``2 R_s`` must exceed ``d_safe + 2E`` by this with ``E > 0``: twice the safety
#: filter's floating-point margin (:data:`planner.executor.limiter.FILTER_MARGIN_M`), so UAVs
#: can come to rest on neighbouring slots
SLOT_SLACK_M = 2e-6


def check_margin(name: str, value) -> float:
    """A tracking margin [m]: a finite real in ``[0, COORD_MAX_M]`` (``ValueError`` naming
    ``name``; :mod:`planner.model.admissible`)."""
    return checks.in_range(name, value, 0.0, COORD_MAX_M)


class TrackingMargin:
    """The effective distances of a :class:`~planner.model.scenario.Scenario` (a mixin: it
    reads ``tracking_margin``, ``profile``, ``safe_distance``, ``ground_clearance``)."""

    @property
    def effective_margin(self) -> float:
        """``E`` [m]: ``tracking_margin``, or the vehicle's when that is ``None`` (0 for the
        point mass, and for a ``vehicle`` the scenario then refuses as not a profile)."""
        e, v = self.tracking_margin, self.vehicle
        if e is not None:
            return e
        return v.tracking_margin if isinstance(v, VehicleProfile) else 0.0

    @property
    def separation(self) -> float:
        """[m] ``d_safe + 2E``: the least pair distance the simulated flight keeps."""
        return self.safe_distance + 2.0 * self.effective_margin

    @property
    def clearance(self) -> float:
        """[m] ``ground_clearance + E``: the least altitude the simulated flight keeps."""
        return self.ground_clearance + self.effective_margin

    def start_box(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` of the box sampled starts are drawn from: the start box, its
        floor raised to :attr:`clearance` when ``E > 0`` (module docstring)."""
        low, high = np.asarray(self.start_low), np.asarray(self.start_high)
        if self.effective_margin > 0 and low[2] < self.clearance:
            low = low.copy()
            low[2] = self.clearance
        return low, high


def check_scenario(sc) -> None:
    """With ``E > 0``: the slots, ``min_altitude`` and the start box leave room for the
    margin (module docstring); ``ValueError`` naming ``tracking_margin`` otherwise."""
    e = sc.effective_margin
    if e == 0:
        return
    where = ("tracking_margin" if sc.tracking_margin is not None
             else f"tracking_margin (vehicle {sc.profile.name!r}'s)")
    slot = 2.0 * sc.safety_radius
    if sc.separation + SLOT_SLACK_M > slot:
        most = max(0.0, (slot - sc.safe_distance - SLOT_SLACK_M) / 2)
        raise ValueError(
            f"{where} E = {e:g} m: the certificate keeps d_safe + 2E = {sc.separation:g} m "
            f"between UAVs, but the barrier's slots are only 2 R_s = {slot:g} m apart "
            f"(safety_radius {sc.safety_radius:g} m); at most E = {most:.6g} m here, or raise "
            f"safety_radius to {(sc.separation + SLOT_SLACK_M) / 2:.6g} m")
    if sc.min_altitude < sc.clearance:
        raise ValueError(
            f"{where} E = {e:g} m: slots may lie at min_altitude = {sc.min_altitude:g} m, "
            f"below ground_clearance + E = {sc.clearance:g} m; raise min_altitude")
    if sc.start_high[2] < sc.clearance:
        raise ValueError(
            f"{where} E = {e:g} m: the start box's top z = {sc.start_high[2]:g} m is below "
            f"ground_clearance + E = {sc.clearance:g} m; raise start_high")


def pad_contact_scenario(sc):
    """The scenario of a phase that leaves or meets the ground on purpose (a mission's
    takeoff and landing, vertical over pads): pairs kept ``d_safe + 2E`` apart as in every
    phase, the ground at ``ground_clearance`` itself (a vehicle on its pad is at the ground;
    docs/model.md §3.7). ``sc`` itself when ``E = 0``."""
    if sc.effective_margin == 0:
        return sc
    return dataclasses.replace(sc, safe_distance=sc.separation, tracking_margin=0.0)


def rederived(sc, changes: dict) -> dict:
    """The ``changes`` of ``Scenario.replace`` with ``start_separation`` derived again
    (``None``) when a new ``vehicle`` or ``tracking_margin`` comes and the old one was the
    derived ``d_safe + 2E`` (a ``safe_distance`` change keeps it, as it always has)."""
    if {"vehicle", "tracking_margin"} & set(changes) and "start_separation" not in changes \
            and sc.start_separation == sc.separation:
        return {"start_separation": None, **changes}
    return changes
