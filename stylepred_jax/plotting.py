"""Figures of predicted motion (paper Fig. 3): skeleton strips and animated GIFs (docs/figures.md).

Every dataset describes its kinematic tree (`MotionDataset.to_motion`, a BVH
template), so one forward-kinematics path serves all of them. Poses are drawn
with y up; each pose is shifted horizontally by the ground truth's root at the
same frame, so a prediction's drift stays visible while the figure stays in
frame. Prediction solid, ground truth dotted. Needs matplotlib (the `viz` extra).
"""
from __future__ import annotations

from typing import Callable, Mapping, Sequence

import numpy as np

from stylepred_jax import io_util
from stylepred_jax.data import bvh

COLORS = ("tab:red", "tab:blue", "tab:green")


def skeleton_points(to_motion: Callable[[np.ndarray], bvh.BVHMotion], frames: np.ndarray,
                    root: str | None = None) -> tuple[np.ndarray, list[tuple[int, int]]]:
  """Raw (T, D) frames -> ((T, P, 3) joint and End Site positions, bones as point pairs).

  `root` names the animated root (the layout's first joint); the points are
  reordered so it is point 0, and the static joints above it (e.g. Bandai's
  `joint_Root` on the floor) are left out of the bones.
  """
  m = to_motion(np.asarray(frames))
  pts = bvh.forward_kinematics(m, end_sites=True)
  bones = bvh.bones(m, end_sites=True)
  r = m.joint_names.index(root) if root is not None else 0
  above, k = set(), m.parents[r]
  while k >= 0:
    above.add(k)
    k = m.parents[k]
  bones = [(a, b) for a, b in bones if a not in above]
  order = [r] + [i for i in range(pts.shape[1]) if i != r]
  where = {old: new for new, old in enumerate(order)}
  return pts[:, order], [(where[a], where[b]) for a, b in bones]


def _centre(points: np.ndarray, ref: np.ndarray) -> np.ndarray:
  """Subtract the reference's root (point 0) horizontal position (x, z) frame by frame."""
  shift = np.zeros_like(ref[:, :1])
  shift[..., 0], shift[..., 2] = ref[:, :1, 0], ref[:, :1, 2]
  return points - shift


def _limits(bones, *arrays: np.ndarray):
  """A cube around the points the bones use, the same for every panel."""
  used = sorted({i for b in bones for i in b})
  pts = np.concatenate([a[..., used, :].reshape(-1, 3) for a in arrays])
  lo, hi = pts.min(0), pts.max(0)
  mid, half = (lo + hi) / 2, (hi - lo).max() / 2 * 1.05
  return [(m - half, m + half) for m in mid]


def _draw(ax, pts: np.ndarray, bones, color: str, style: str, lw: float = 1.6, alpha: float = 1.0):
  for a, b in bones:
    # matplotlib's 3-D axes put their z up: draw (x, z, y) so the data's y is vertical.
    ax.plot([pts[a, 0], pts[b, 0]], [pts[a, 2], pts[b, 2]], [pts[a, 1], pts[b, 1]],
            style, color=color, lw=lw, alpha=alpha)


def _setup_axes(ax, lims, title: str):
  (x0, x1), (y0, y1), (z0, z1) = lims
  ax.set_xlim(x0, x1), ax.set_ylim(z0, z1), ax.set_zlim(y0, y1)
  ax.set_box_aspect((1, 1, 1))
  ax.view_init(elev=12, azim=-60)
  ax.set_xticks([]), ax.set_yticks([]), ax.set_zticks([])
  ax.set_title(title, fontsize=8)


def pose_strip(path: str, gt: np.ndarray, preds: Mapping[str, np.ndarray], bones,
               frames: Sequence[int], frame_titles: Sequence[str], title: str = "") -> None:
  """PNG: one row per method, one column per chosen future frame.

  gt: (H, P, 3) ground-truth future points; preds[name]: (H, P, 3) predicted.
  """
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt
  g = _centre(gt, gt)
  ps = {k: _centre(v, gt) for k, v in preds.items()}
  sel = list(frames)
  lims = _limits(bones, g[sel], *(p[sel] for p in ps.values()))
  fig = plt.figure(figsize=(1.9 * len(sel), 2.3 * len(ps) + 0.4))
  for r, (name, p) in enumerate(ps.items()):
    for c, (f, ft) in enumerate(zip(sel, frame_titles)):
      ax = fig.add_subplot(len(ps), len(sel), r * len(sel) + c + 1, projection="3d")
      _draw(ax, g[f], bones, "black", ":", lw=1.3)
      _draw(ax, p[f], bones, COLORS[r % len(COLORS)], "-")
      _setup_axes(ax, lims, f"{name}\n{ft}" if c == 0 else ft)
  if title:
    fig.suptitle(title + "   (solid: prediction, dotted: ground truth)", fontsize=9)
  fig.tight_layout()
  io_util.atomic_savefig(fig, path, dpi=110)
  plt.close(fig)


def animation_gif(path: str, past: np.ndarray, gt: np.ndarray, preds: Mapping[str, np.ndarray],
                  bones, fps: float, title: str = "") -> None:
  """GIF: the past (grey), then each method's prediction (solid) over the ground truth (dotted).

  past: (T0, P, 3); gt and preds[name]: (H, P, 3). Methods side by side.
  """
  import matplotlib
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt
  from matplotlib.animation import FuncAnimation, PillowWriter
  ref = np.concatenate([past, gt])
  seq_gt = _centre(ref, ref)
  seqs = {k: _centre(np.concatenate([past, v]), ref) for k, v in preds.items()}
  lims = _limits(bones, seq_gt, *seqs.values())
  t0 = len(past)
  fig = plt.figure(figsize=(3.0 * len(seqs), 3.3))
  axes = [fig.add_subplot(1, len(seqs), i + 1, projection="3d") for i in range(len(seqs))]

  def update(t):
    for i, (ax, (name, s)) in enumerate(zip(axes, seqs.items())):
      ax.cla()
      if t < t0:
        _draw(ax, seq_gt[t], bones, "dimgray", "-")
        when = f"past {(t - t0 + 1) * 1000 / fps:+.0f} ms"
      else:
        _draw(ax, seq_gt[t], bones, "black", ":", lw=1.3)
        _draw(ax, s[t], bones, COLORS[i % len(COLORS)], "-")
        when = f"future +{(t - t0 + 1) * 1000 / fps:.0f} ms"
      _setup_axes(ax, lims, f"{name}: {when}")
    if title:
      fig.suptitle(title, fontsize=9)
    return []

  anim = FuncAnimation(fig, update, frames=len(seq_gt), blit=False)
  with io_util.atomic_output(path) as tmp:
    anim.save(tmp, writer=PillowWriter(fps=max(1, int(round(fps)))), dpi=100)
  plt.close(fig)


def fan_plot(path: str, ws, arrays: Mapping[str, np.ndarray], col: int, joint_name: str) -> bool:
  """PNG of window 0's sampled futures of one frame column; False without matplotlib."""
  try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
  except ImportError:
    from absl import logging
    logging.warning("matplotlib not installed: no %s", path)
    return False
  raw, gt, det = arrays["samples"], arrays["ground_truth"], arrays["deterministic"]
  t_past, t_fut = np.arange(-ws.past + 1, 1), np.arange(1, ws.horizon + 1)
  fig, ax = plt.subplots(figsize=(6, 3.5))
  ax.plot(t_past, ws.windows[0, :ws.past, col], "k-", label="past")
  ax.plot(t_fut, gt[0, :, col], "k:", label="ground truth")
  for k in range(len(raw)):
    ax.plot(t_fut, raw[k, 0, :, col], "-", color="tab:blue", alpha=0.35, lw=1)
  ax.plot(t_fut, det[0, :, col], "-", color="tab:red", label="deterministic (mixture mean)")
  ax.set_xlabel("frame")
  ax.set_ylabel(f"exp-map component, joint {joint_name}")
  ax.set_title(f"{len(raw)} sampled futures ({ws.label_names[ws.labels[0]]})")
  ax.legend(fontsize=7)
  fig.tight_layout()
  io_util.atomic_savefig(fig, path, dpi=120)
  plt.close(fig)
  return True


def window_figures(stem: str, ds, ws, base: np.ndarray, preds: Mapping[str, np.ndarray], title: str,
                   gif_past: int = 10) -> dict:
  """STEM.png (poses at the scored horizons) and STEM.gif of one window and the models'
  predictions of it; returns the record the plot main writes as STEM.json.

  `base`: (1, past + horizon, D) raw frames of the window in `ds`'s layout without its
  one-hot; `preds`: name -> (horizon, D) raw predicted frames in the same layout.
  """
  import os
  from stylepred_jax import metrics
  root = ds.layout.joint_names[0]
  past_pts, bones = skeleton_points(ds.to_motion, base[0, :ws.past], root)
  gt_pts, _ = skeleton_points(ds.to_motion, base[0, ws.past:], root)
  pred_pts = {k: skeleton_points(ds.to_motion, v, root)[0] for k, v in preds.items()}
  hms, frames = metrics.scored_horizons(ws.fps, ws.horizon)
  frames = list(frames)
  os.makedirs(os.path.dirname(stem) or ".", exist_ok=True)
  pose_strip(stem + ".png", gt_pts, pred_pts, bones, frames, [f"{h} ms" for h in hms], title)
  k = min(max(gif_past, 1), ws.past)
  animation_gif(stem + ".gif", past_pts[-k:], gt_pts, pred_pts, bones, ws.fps, title)
  err = {n: np.asarray(metrics.euler_error(v[None], base[:, ws.past:], ds.layout, ws.wrap_euler)
                       )[0, frames].tolist() for n, v in preds.items()}
  return {"set": ws.name, "fps": ws.fps, "horizons_ms": hms, "horizon_frames": frames,
          "units": "dataset units (synthetic m, Human3.6M mm, BVH as the file), y up",
          "bones": [list(b) for b in bones], "euler_error_rad": err,
          "past": np.round(past_pts, 4).tolist(), "ground_truth": np.round(gt_pts, 4).tolist(),
          "predictions": {n: np.round(v, 4).tolist() for n, v in pred_pts.items()}}
