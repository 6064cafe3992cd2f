"""``agro envelope``: which throws and drive-offs AGRO survives, and how sure we are.

Four sweeps on the graph's closed loop (:mod:`agro_bringup.closed_loop`), controllers side
by side (``--laws``: ``off``, the paper's ``pd``, ``min-time``; default ``off,pd``):

- ``throw``: release height x roll x pitch (optionally rates and vertical speed), from the
  paper's drop (wheels preset at 45 deg). Heat maps of the touchdown attitude error, the
  body rate at touchdown, whether all four wheels landed within 30 ms, and the peak g.
- ``drive-off``: forward speed x ledge height, steering at 0 as the wheels leave the edge
  (the tip over the edge is simulated). For each ledge height: the speeds that land on
  four wheels within the success angle.
- ``monte-carlo``: one scenario, N draws of what is uncertain on the real robot (the
  "estimate" parameters of robot.yaml within stated spreads, IMU noise, bias and latency,
  the detection delay), many draws to one simulator batch: per case and law the tails of
  the touchdown error and body rate (p50, p95, p99, p99.9, the worst, each percentile with
  a distribution-free 95 % interval), the failure rate with its Wilson interval, the ten
  worst draws, the parameters ranked by how much they move the tail, and, with two or
  more laws, the laws draw by draw against the first. ``--paper`` runs the paper's four
  cases (drop and ledge, preset and from driving) on the same draws (issue 13's
  robustness targets: 2 deg, 0.3 rad/s at the 95th percentile).
- ``tumble``: the paper's cases and the garden-wall throw with an initial rate about one
  axis at a time (roll, pitch, yaw; up to 90 deg/s): per cell each law's touchdown error,
  whether min-time lands within 2 deg and, where not, whether it beats pd.

Modules: :mod:`.sweeps` (the setting, chunks and each sweep's cells), :mod:`.runner`
(a chunk, the worker pool, Dask, the cache), :mod:`.stats` (verdicts, percentiles,
tails, pairs), :mod:`.plots` (CSV and pictures), :mod:`.cli` (the command line). The
names below are re-exported for scripts and tests.
"""
from agro_bringup.envelope.cli import main, parse_cases, parse_laws, parser  # noqa: F401
from agro_bringup.envelope.plots import (plot_drive_off, plot_monte_carlo,  # noqa: F401
                                         plot_throw, write_csv)
from agro_bringup.envelope.runner import (Progress, check_dask_address,  # noqa: F401
                                          check_workers, max_workers, run_chunk, run_chunks)
from agro_bringup.envelope.stats import (EQUAL_ERROR_DEG, QUANTILES, error_deg,  # noqa: F401
                                         percentile, quantile_interval, safe_speeds, spearman,
                                         summarise_monte_carlo, summarise_paired,
                                         summarise_robustness, summarise_tails,
                                         summarise_tumble, tail_figures, tail_ranking,
                                         wilson_interval)
from agro_bringup.envelope.sweeps import (DEFAULT_LAWS, LAWS, MC_CHUNK_SIZE,  # noqa: F401
                                          PAPER_FOUR, SENSOR_SPREADS, SPREADS,
                                          SUCCESS_ANGLE_DEG, SUCCESS_SPREAD_S,
                                          TARGET_ERROR_DEG, TARGET_RATE_RAD_S, TUMBLE_AXES,
                                          Chunk, DrawSpec, EnvelopeError, Setting, _chunked,
                                          case_label, code_digest, default_setting,
                                          draw_specs, drive_off_chunks, fixed_detection,
                                          monte_carlo_chunks, parse_range, scenario_of,
                                          throw_chunks, tumble_chunks)
