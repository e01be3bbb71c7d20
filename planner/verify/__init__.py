"""Verification of a plan's flight by a vehicle model this project did not write: RotorPy's
multirotor dynamics and SE3 controller (docs/verification.md).

- :mod:`.reference` — the timed reference of a saved mission or of an export folder;
- :mod:`.airframe` — which RotorPy airframe flies it, refused when none covers the profile;
- :mod:`.wind` — ``--wind`` (RotorPy's none / constant / Dryden winds);
- :mod:`.engine` — the flight (RotorPy's batched PyTorch engine, or its numpy one);
- :mod:`.metrics` (pure numpy) and :mod:`.measure` — tracking error, continuous-time pair
  separation, ground clearance, arrival, audit;
- :mod:`.report` and :mod:`.cli` — ``python -m planner.verify``.

RotorPy is the optional extra ``[dynamics]``; nothing here imports it (or PyTorch) until a
flight is asked for.
"""
