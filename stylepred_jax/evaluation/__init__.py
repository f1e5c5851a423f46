"""Evaluation protocols, chosen by `config.eval.protocol` (docs/protocols.md).

A protocol turns the dataset and the config into named *window sets*
(`WindowSet`): raw windows of past + future frames, each with a label and the
id of the independent unit (clip or subsequence) it was cut from. `run`
scores every method on every set with the one Euler-error path, and
`report` writes the one results schema:

  results["sets"][set_name][label or "average"][method] = summary

with `summary = {"mean", "ci95", "n", "n_clusters"}` (t-interval over units,
`stylepred_jax.metrics`). Registering a protocol is one module and one
`register_protocol` call.
"""
from __future__ import annotations

from typing import Callable

from stylepred_jax.evaluation.common import WindowSet, evaluate_sets, method_errors, predict_in_chunks  # noqa: F401
from stylepred_jax.evaluation.registry import get_protocol, known_protocols, register_protocol  # noqa: F401

# The built-in protocols register themselves on import (after the registry exists).
from stylepred_jax.evaluation import labelled, mpjpe, srnn  # noqa: F401,E402
