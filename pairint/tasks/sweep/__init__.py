"""Optuna hyperparameter search over Stage 1 or Stage 2: ``pairint sweep stage1|stage2 n_trials=N ...``.

One study per search space and dataset, kept in an RDB storage (sqlite under mlruns/ by default; any
SQLAlchemy URL lets workers on several machines share one study, and rerunning the command resumes it).
Each trial composes the stage config with its sampled values (config-group choices such as
``features=motion`` as compose overrides), trains into ``<out>/trial_<n>/`` with the shared feature cache,
reports the stage's val metric each epoch to the pruner and returns the val objective.

MLflow: one parent run per study (its id is a study user attr, so a resumed study reuses it) and one child
run per trial, all in the stage's experiment with the same params and metrics, so trials compare side by
side. The parent gets the optimisation history, parameter importances and a CSV of all trials;
``<out>/best_config.yaml`` holds the best trial's full config for ``pairint train <stage> config=FILE``.

Rooms: :mod:`~pairint.tasks.sweep.space` (search space, sweep vs stage overrides),
:mod:`~pairint.tasks.sweep.study` (storage, sampler, pruner, locks), :mod:`~pairint.tasks.sweep.parent_run`
(the MLflow parent run), :mod:`~pairint.tasks.sweep.report` (trials.csv, plots, best config) and
:mod:`~pairint.tasks.sweep.runner` (``run_sweep`` and the stage trainers of :data:`SWEEP_TARGETS`).
"""

from __future__ import annotations

from pairint.tasks.sweep.parent_run import ParentRun
from pairint.tasks.sweep.report import write_best_config, write_report
from pairint.tasks.sweep.runner import SWEEP_TARGETS, FailureGuard, OptunaPruning, run_sweep, trial_config
from pairint.tasks.sweep.space import SWEEP_CONFIG, Param, SearchSpace, parse_param, split_overrides, sweep_keys
from pairint.tasks.sweep.study import checked_study, study_pruner, study_sampler, study_storage

__all__ = ["SWEEP_CONFIG", "SWEEP_TARGETS", "FailureGuard", "OptunaPruning", "Param", "ParentRun", "SearchSpace",
           "checked_study", "parse_param", "run_sweep", "split_overrides", "study_pruner", "study_sampler",
           "study_storage", "sweep_keys", "trial_config", "write_best_config", "write_report"]
