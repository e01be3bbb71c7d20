"""From plan to flight stack (docs/model.md §11): the local frame on WGS-84 (:mod:`.geo`),
per-UAV missions as QGroundControl ``.plan`` and MAVLink ``QGC WPL 110`` files with the timed
reference as CSV (:mod:`.mission`), the validation report of the plan's flight through the
executor (:mod:`.report`), the whole export folder (:mod:`.bundle`) and the interactive
plotly view of a recorded run (:mod:`.html`).

The submodules import their heavy dependencies (pymap3d, matplotlib, plotly) when called.
"""

__all__ = ["geo", "mission", "report", "bundle", "html"]
