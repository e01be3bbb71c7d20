"""Global sensitivity of the barrier to the hybrid's gains, the vehicle limits and the
engagement: Sobol indices (Saltelli sampling) or Morris screening, with SALib.

Inputs (ranges in a TOML file, default ``scenarios/sensitivity.toml``; :data:`PARAMETERS`):
the hybrid's gains ``k_att`` (k_a), ``k_rep`` (k_r), ``omega`` and ``eta`` (its PSO inertia
and field weights; ``beta_max`` optional), ``sensing_radius`` (R_sense), ``v_max``,
``a_max``, ``threat_speed``, ``start_box_scale`` (a factor on every edge of the start box,
its x-y centre and floor kept, as :meth:`Scenario.scaled` grows it) and ``sigma`` (the
crossing point's spread, docs/model.md §8.4).

Outputs, per sample and law (:data:`LAWS`: the online hybrid in the two-phase deployment, and
planned flight of the hex layout), each the mean over the sample's ``T`` trials:

- ``coverage_at_arrival_pct`` — coverage by the UAVs deployed by ``t_arrive``
  (:mod:`analysis.metrics`);
- ``time_to_full_barrier_s`` — when the last UAV hovered; a trial whose barrier is not
  complete within the horizon ``H`` ("never") counts as ``H`` and is flagged: the column
  ``never_full`` holds the fraction of such trials (a right-censored output, stated as such);
- ``violations`` — separation-violation onsets over the run (both laws fly behind the
  certified safety filter, so this is 0 unless a start pair is closer than ``d_safe``);
- ``min_pair_distance_m`` — the closest any two UAVs came during the run (the margin the
  violation count thresholds);
- ``capture_prob`` — probability that the Gaussian crossing point ``Normal(T1, sigma^2 I)``
  falls in the disks deployed by ``t_arrive`` (exact, docs/model.md §8.4), with the sample's
  ``sigma``.

Design choices that make it deterministic and cheap:

- *Common random numbers.* Every sample flies the same ``T`` trials, the streams
  ``trial_rngs(seed, n, T)``: an evaluation is a deterministic function of the seed and its
  sample's values, so the indices are those of the ``T``-trial mean and the start positions'
  noise is not attributed to any parameter. The design (SALib's scrambled Sobol' / Morris
  sampler) is seeded with ``seed`` too.
- *One flight per distinct flight.* ``sigma`` and ``threat_speed`` do not enter a flight (the
  executor reads the threat only through the default horizon, and the horizon here is fixed),
  and planned flight reads no hybrid gain and no ``R_sense``; rows of a chunk that differ
  only there share one simulated flight (:func:`flight_inputs`; a test checks the premise).
- *Batched trials.* The ``T`` trials of a flight are one vectorised :func:`run`.
- *Resumable chunks.* Rows are evaluated in chunks (whole Saltelli blocks or Morris
  trajectories), each stored as a frame file of :mod:`analysis.experiment.store` under
  ``DIR/parts/`` (header with the study's key and the row range, checksum of the decoded
  columns); a rerun loads the sound parts and computes only the missing ones. The key is
  built from the source of the simulation, the metrics and this package
  (:data:`~analysis.sensitivity.design.STUDY_SOURCES`), so no edit to them can leave a stale
  part in use.

The package, by job: :mod:`.params` (the parameters, their ranges, one sample),
:mod:`.design` (:class:`StudyConfig`, the sample matrix), :mod:`.runs` (the flights and
outputs of a chunk), :mod:`.indices` (Sobol, Morris, the most influential parameters),
:mod:`.figure`, :mod:`.study` (:func:`run_study`, the stored parts and outputs) and
:mod:`.cli`.

CLI::

    python -m analysis.sensitivity --samples 1024 --out DIR [--method sobol|morris]
        [--ranges FILE.toml] [--n 10] [--trials-per-sample 8] [--seed 0] [--horizon S]
        [--scheduler local|tcp://HOST:PORT] [--dask-workers K] [--quick]

writes ``DIR/samples.parquet`` (inputs and outputs per sample), ``DIR/indices.csv`` (tidy:
``law, output, parameter, index, value, conf``), ``DIR/indices.json`` and
``DIR/sensitivity.png``, and prints the three most influential parameters per output (by
``ST``, Morris: ``mu_star``) with their 95 % confidence intervals; an index whose interval is
wider than the index itself prints as ``n/r`` (not resolved). ``--quick`` is a smoke test of
the pipeline: its output, its ``indices.json`` and its figure's title say that its indices
are not meaningful.
"""

from __future__ import annotations

from analysis.sensitivity.cli import DEFAULTS, QUICK, main
from analysis.sensitivity.design import (STUDY_SOURCES, StudyConfig, design, horizon_of,
                                         sample_design, validate_design)
from analysis.sensitivity.figure import plot_indices
from analysis.sensitivity.indices import (UNRESOLVED, analyze, morris_indices, resolved,
                                          sobol_indices, top_parameters, top_text)
from analysis.sensitivity.params import (ALIASES, DEFAULT_RANGES, LAWS, METHODS, NEVER_COLUMN,
                                         OUTPUTS, PARAMETERS, apply_sample, check_ranges,
                                         flight_inputs, load_ranges)
from analysis.sensitivity.runs import (ChunkTask, FlightOutputs, evaluate_rows, evaluate_task,
                                       flight_outputs, fly, output_columns)
from analysis.sensitivity.study import SMOKE_NOTE, Study, run_study, write_outputs

__all__ = ["PARAMETERS", "ALIASES", "LAWS", "OUTPUTS", "NEVER_COLUMN", "METHODS",
           "DEFAULT_RANGES", "STUDY_SOURCES", "QUICK", "DEFAULTS", "SMOKE_NOTE", "UNRESOLVED",
           "StudyConfig", "Study", "load_ranges", "check_ranges", "apply_sample",
           "flight_inputs", "sample_design", "design", "horizon_of", "validate_design", "fly",
           "FlightOutputs", "flight_outputs", "evaluate_rows", "ChunkTask", "evaluate_task",
           "output_columns", "analyze", "sobol_indices", "morris_indices", "resolved",
           "top_parameters", "top_text", "plot_indices", "run_study", "write_outputs", "main"]
