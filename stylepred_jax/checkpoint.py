"""Checkpoints: one orbax `CheckpointManager` behind a small interface.

A checkpoint holds the train state (params, optimiser state, step), the run's
base RNG key and a JSON metadata record: the data-iterator position, the
resolved config, the normaliser and the layouts (docs/workdir.md). Training
in a workdir that has one resumes from the latest by itself.
"""
from __future__ import annotations

import os
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from stylepred_jax.errors import ConfigError


class Checkpointer:
  def __init__(self, workdir: str, max_to_keep: int = 3, subdir: str = "checkpoints"):  # LAST_DIR
    self.directory = os.path.abspath(os.path.join(workdir, subdir))
    self._mngr = ocp.CheckpointManager(
        self.directory,
        options=ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True,
                                             enable_async_checkpointing=False),
        item_names=("state", "meta"))

  def latest_step(self) -> int | None:
    return self._mngr.latest_step()

  def all_steps(self) -> list[int]:
    return list(self._mngr.all_steps())

  def save(self, step: int, state: Any, rng: jax.Array, meta: dict) -> None:
    # `rng` is a raw uint32 key (jax.random.PRNGKey), stored as an array.
    tree = {"params": state.params, "opt_state": state.opt_state, "step": state.step, "rng": rng}
    if jax.process_count() > 1:
      # The state is replicated: every process holds it whole. Save host copies, so
      # the checkpoint has the same layout whatever the number of processes.
      tree = jax.tree_util.tree_map(lambda x: np.asarray(x.addressable_data(0)), tree)
    self._mngr.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(tree),
                                                  meta=ocp.args.JsonSave(meta)))
    self._mngr.wait_until_finished()

  def read_meta(self, step: int | None = None) -> dict:
    """The JSON metadata of a checkpoint (latest by default), without its arrays."""
    step = self.latest_step() if step is None else step
    if step is None:
      raise FileNotFoundError(f"no checkpoint in {self.directory}")
    got = self._mngr.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))
    return dict(got["meta"])

  def restore(self, state: Any, rng: jax.Array, step: int | None = None) -> tuple[Any, jax.Array, dict]:
    """Restore into the structure of `state` (a freshly initialised TrainState).

    A structure or shape mismatch raises one short ConfigError naming the
    checkpoint and the config keys that differ from its metadata.
    """
    step = self.latest_step() if step is None else step
    if step is None:
      raise FileNotFoundError(f"no checkpoint in {self.directory}")
    target = {"params": state.params, "opt_state": state.opt_state, "step": state.step,
              "rng": rng}
    abstract = jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, target)
    try:
      got = self._mngr.restore(step, args=ocp.args.Composite(
          state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore()))
    except Exception as e:  # orbax raises ValueError/KeyError/TypeError with huge messages
      raise ConfigError(f"{self.directory}/{step}: the checkpoint does not fit the model the "
                        f"config builds ({type(e).__name__}: {str(e).splitlines()[0][:200]})") from None
    tree = got["state"]
    new_state = state.replace(params=tree["params"], opt_state=tree["opt_state"], step=tree["step"])
    return new_state, tree["rng"], dict(got["meta"])

  def restore_params(self, params_like: Any, step: int | None = None) -> tuple[Any, int]:
    """(params, step): the params alone, into the structure of `params_like` (arrays or
    `jax.ShapeDtypeStruct`s, e.g. `models.param_shapes`); the optimiser state stays on disk.
    """
    step = self.latest_step() if step is None else step
    if step is None:
      raise FileNotFoundError(f"no checkpoint in {self.directory}")
    abstract = {"params": jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, params_like)}
    try:
      got = ocp.PyTreeCheckpointer().restore(
          os.path.join(self.directory, str(step), "state"),
          args=ocp.args.PyTreeRestore(abstract, partial_restore=True,
                                      restore_args=ocp.checkpoint_utils.construct_restore_args(abstract)))
    except Exception as e:  # orbax raises ValueError/KeyError/TypeError with huge messages
      raise ConfigError(f"{self.directory}/{step}: the checkpoint's params do not fit the model the "
                        f"config builds ({type(e).__name__}: {str(e).splitlines()[0][:200]})") from None
    want = jax.tree_util.tree_flatten_with_path(abstract["params"])[0]
    have = jax.tree_util.tree_flatten_with_path(got["params"])[0]
    bad = [f"{jax.tree_util.keystr(pw)}: checkpoint {tuple(h.shape)}, model {tuple(w.shape)}"
           for (pw, w), (_, h) in zip(want, have) if tuple(w.shape) != tuple(h.shape)]
    if len(want) != len(have) or bad:
      raise ConfigError(f"{self.directory}/{step}: the checkpoint's params do not fit the model the "
                        f"config builds ({'; '.join(bad[:3]) or 'another parameter tree'})")
    return got["params"], int(step)

  def close(self) -> None:
    self._mngr.close()


# Checkpoint choice (`config.train.select`) lives here and nowhere else: training asks
# `tracks_best`, everything that scores or loads a workdir asks `restore_selected_params`.
SELECT = ("last", "val")          # the values of config.train.select
LAST_DIR = "checkpoints"          # the latest `max_to_keep` checkpoints, for resume
BEST_DIR = "checkpoints_best"     # the lowest-val-error checkpoint (train.select = "val")


def _check_select(select: str) -> None:
  if select not in SELECT:
    raise ConfigError(f"config.train.select={select!r}; expected one of {list(SELECT)}")


def tracks_best(select: str) -> bool:
  """Whether training keeps a best-val checkpoint beside the latest ones."""
  _check_select(select)
  return select == "val"


def best_checkpointer(workdir: str) -> Checkpointer:
  return Checkpointer(workdir, 1, BEST_DIR)


def selected_checkpointer(workdir: str, select: str, max_to_keep: int = 3) -> Checkpointer:
  """The checkpointer whose latest step is the one `train.select` scores ("last" | "val").

  Raises FileNotFoundError naming the folder when it holds no checkpoint.
  """
  ck = best_checkpointer(workdir) if tracks_best(select) else Checkpointer(workdir, max_to_keep)
  if ck.latest_step() is None:
    ck.close()
    what = "val-selected checkpoint" if select == "val" else "checkpoint; run training first"
    raise FileNotFoundError(f"train.select={select!r} but no {what} under {ck.directory}")
  return ck


def restore_selected_params(workdir: str, select: str, params_like: Any,
                            which: str = "selected") -> tuple[Any, dict]:
  """(params, info) of the checkpoint a workdir's evaluation scores.

  `which="selected"`: the best-val checkpoint when `select == "val"`, else the
  latest; `"latest"`: the latest whatever `select` says. `info` is
  {"step", "selected_by"[, "val_error"]}, as results.json records it.
  """
  if which not in ("selected", "latest"):
    raise ValueError(f"which={which!r}; expected 'selected' or 'latest'")
  use = select if which == "selected" else "last"
  ck = selected_checkpointer(workdir, use)
  try:
    params, step = ck.restore_params(params_like)
    info = {"step": step, "selected_by": use}
    if use == "val":
      info["val_error"] = ck.read_meta(step).get("val_error")
    return params, info
  finally:
    ck.close()
