"""From plan to flight stack (docs/model.md §11, docs/flight-stack.md): the local frame on
WGS-84 (:mod:`.geo`), the certified flight every UAV is to fly on one clock (:mod:`.timeline`),
per-UAV autopilot missions from it (:mod:`.mission`, with the MAVLink numbers and per-firmware
rules of :mod:`.mavlink`) written as QGroundControl ``.plan``, MAVLink ``QGC WPL 110`` and timed
reference CSV files (:mod:`.formats`), the validation report of the flight through the
executor (:mod:`.report`) and of the whole mission (:mod:`.audit`), the swarm-show trajectory
files (:mod:`.show`: the piecewise cubics of :mod:`.spline` as a Skybrush ``.skyc``,
:mod:`.skyc`, and Crazyswarm2 CSVs, :mod:`.crazyswarm`), the whole export folder
(:mod:`.bundle`) and the interactive plotly view of a recorded run (:mod:`.html`).

The submodules import their heavy dependencies (pymap3d, matplotlib, plotly) when called.
"""

__all__ = ["geo", "timeline", "mavlink", "mission", "formats", "report", "audit", "spline",
           "skyc", "crazyswarm", "show", "bundle", "html"]
