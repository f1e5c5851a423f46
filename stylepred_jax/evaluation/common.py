"""The scoring path every protocol shares: batched rollout -> de-normalise -> Euler error."""
from __future__ import annotations

import dataclasses
import hashlib
from typing import Any, Callable, Mapping

import jax.numpy as jnp
import numpy as np

from stylepred_jax import metrics
from stylepred_jax.data.pipeline import Normalizer
from stylepred_jax.layout import FrameLayout


UNITS = {"euler": "radians", "mpjpe": "mm"}


@dataclasses.dataclass
class WindowSet:
  """Raw evaluation windows of one protocol setting.

  windows: (S, past + horizon, D) in the dataset's full layout.
  labels: (S,) label index; clusters: (S,) id of the independent unit.
  """
  name: str
  windows: np.ndarray
  labels: np.ndarray
  clusters: np.ndarray
  label_names: tuple[str, ...]
  past: int
  horizon: int
  fps: float
  wrap_euler: bool = False
  missing: list = dataclasses.field(default_factory=list)
  metric: str = "euler"        # euler (radians) | mpjpe (3D joint error, mm; H3.6M frames only)

  @property
  def unit(self) -> str:
    return UNITS[self.metric]

  def fingerprint(self, layout: FrameLayout) -> str:
    """Hash of the windows' joint rotations: paired comparisons check that two runs
    scored the same windows (whatever extra columns a method's frames carry)."""
    cols = [c for t in layout.rot_columns for c in t if c >= 0]
    return hashlib.sha256(np.ascontiguousarray(self.windows[..., cols], np.float32).tobytes()
                          ).hexdigest()[:16]


def predict_in_chunks(predict: Callable, params, seeds: np.ndarray, horizon: int,
                      chunk: int) -> np.ndarray:
  """Batched rollout in fixed-size chunks (the last padded) so it compiles once."""
  s = seeds.shape[0]
  chunk = min(chunk, s)
  out = []
  for i in range(0, s, chunk):
    x = seeds[i:i + chunk]
    pad = chunk - x.shape[0]
    if pad:
      x = np.concatenate([x, np.repeat(x[-1:], pad, 0)], 0)
    out.append(np.asarray(predict(params, jnp.asarray(x), horizon))[:chunk - pad])
  return np.concatenate(out, 0)


def method_errors(predict: Callable, params, norm: Normalizer, layout: FrameLayout,
                  windows: np.ndarray, past: int, horizon: int, chunk: int,
                  wrap: bool = False, with_npss: bool = False):
  """(S, past + horizon, D) raw windows -> (S, horizon) Euler errors of one method.

  Ground truth goes through normalise -> denormalise like the predictions, so
  dropped dimensions sit at their training mean on both sides (Martinez).
  `with_npss=True` also returns the (S, horizon, E) Euler angles of
  prediction and ground truth, for NPSS.
  """
  x = norm.normalize(windows)
  pred = predict_in_chunks(predict, params, x[:, :past], horizon, chunk)
  pe = metrics.to_euler(jnp.asarray(norm.denormalize(pred)), layout)
  ge = metrics.to_euler(jnp.asarray(norm.denormalize(x[:, past:past + horizon])), layout)
  err = np.asarray(metrics.euler_error_from_angles(pe, ge, wrap=wrap))
  return (err, np.asarray(pe), np.asarray(ge)) if with_npss else err


def position_errors(predict: Callable, params, norm: Normalizer, space: str, windows: np.ndarray,
                    past: int, horizon: int, chunk: int) -> np.ndarray:
  """(S, past + horizon, D) raw H3.6M windows -> (S, horizon) MPJPE in mm of one method.

  `space="frames"`: the method predicts normalised frames, which are de-normalised and
  put through the protocol's kinematics (`data.h36m.joint_positions_mm`).
  `space="xyz"`: it maps the past 22-joint positions in metres (`data.h36m.positions_m`)
  to future ones. The ground truth is the raw future through the same kinematics.
  """
  from stylepred_jax.data import h36m
  gt32 = np.asarray(h36m.joint_positions_mm(np.asarray(windows[:, past:past + horizon], np.float64)))
  if space == "xyz":
    pred = predict_in_chunks(predict, params, h36m.positions_m(windows[:, :past]), horizon, chunk)
    pred32 = metrics.fill_skeleton(np.asarray(pred, np.float64).reshape(*pred.shape[:2], 22, 3) * 1000.0,
                                   gt32)
  else:
    x = norm.normalize(windows)
    pred = predict_in_chunks(predict, params, x[:, :past], horizon, chunk)
    pred32 = np.asarray(h36m.joint_positions_mm(np.asarray(norm.denormalize(pred), np.float64)))
  return metrics.mpjpe(pred32, gt32)


def method_space(spec) -> tuple[Callable, Any, str]:
  """A method entry `(predict, params)` or `(predict, params, space)` -> all three."""
  return (spec[0], spec[1], spec[2] if len(spec) > 2 else "frames")


def scored_horizons(ws: WindowSet) -> tuple[list[int], tuple[int, ...]]:
  return metrics.scored_horizons(ws.fps, ws.horizon)


def summaries(err: np.ndarray, ws: WindowSet, seed: int, angles=None) -> dict[str, dict]:
  """{label name: summary, ..., "average": summary} of one method's (S, T) errors.

  With `angles = (pred_euler, gt_euler)` each summary also has `npss` over the
  first second of the predicted future (`metrics.NPSS_MS`; Gopalakrishnan et
  al. 2019). Where the set's angles
  wrap (`wrap_euler`: BVH rest poses near +-180 deg) they are unwrapped over
  time first, as the error is wrap-aware: a 2 pi jump is no motion, but it
  would add spectral power (docs/protocols.md).
  """
  _, frames = scored_horizons(ws)
  if angles is not None:
    k = metrics.npss_frames(ws.fps, ws.horizon)
    angles = tuple(np.asarray(a, np.float64)[:, :k] for a in angles)
    if ws.wrap_euler:
      angles = tuple(np.unwrap(a, axis=1) for a in angles)
  out = {}
  for lab in list(np.unique(ws.labels)) + [None]:
    sel = np.ones(len(err), bool) if lab is None else ws.labels == lab
    s = metrics.summarize(err[sel], frames, ws.clusters[sel], seed)
    if angles is not None:
      s["npss"] = metrics.npss(angles[0][sel], angles[1][sel])
    out["average" if lab is None else ws.label_names[int(lab)]] = s
  return out


def evaluate_sets(methods: Mapping[str, tuple[Callable, object]], sets: list[WindowSet],
                  norm: Normalizer, layout: FrameLayout, chunk: int, seed: int
                  ) -> tuple[dict, dict[str, np.ndarray]]:
  """Score every method on every set.

  Returns (sets_json, arrays): `sets_json[set][label][method] = summary`, and
  the per-window errors (`"{set}/{method}"`, `"{set}/labels"`, `"{set}/clusters"`)
  for paired comparisons.
  """
  out, arrays = {}, {}
  for ws in sets:
    hms, _ = scored_horizons(ws)
    table: dict[str, dict] = {}
    for name, spec in methods.items():
      predict, params, space = method_space(spec)
      if ws.metric == "mpjpe":
        err, angles = position_errors(predict, params, norm, space, ws.windows, ws.past, ws.horizon,
                                      chunk), None
      elif space != "frames":
        continue                      # a position-space method has no joint angles to score
      else:
        err, pe, ge = method_errors(predict, params, norm, layout, ws.windows, ws.past, ws.horizon,
                                    chunk, ws.wrap_euler, with_npss=True)
        angles = (pe, ge)
      arrays[f"{ws.name}/{name}"] = err.astype(np.float32)
      for lab, summ in summaries(err, ws, seed, angles).items():
        table.setdefault(lab, {})[name] = summ
    arrays[f"{ws.name}/labels"] = ws.labels
    arrays[f"{ws.name}/clusters"] = ws.clusters
    out[ws.name] = {"horizons_ms": hms, "fps": ws.fps, "fingerprint": ws.fingerprint(layout),
                    "metric": ws.metric, "unit": ws.unit,
                    "npss_angles": "euler, unwrapped over time" if ws.wrap_euler else "euler",
                    "npss_ms": int(round(metrics.npss_frames(ws.fps, ws.horizon) * 1000 / ws.fps)),
                    "labels": table, "missing": ws.missing}
  return out, arrays
