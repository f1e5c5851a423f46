"""Built-in synthetic stylized walking (docs/data.md): seeded, procedural, fast.

Each clip is a walk cycle in the paper's frame layout (eq. 2): root position,
root velocity (finite difference at `fps`), then one exp-map per joint. Styles
differ subtly, the way the stylized sets do: tempo, stride, arm swing, elbow
bend, posture offsets (spine lean, head pitch), hip sway and left/right
asymmetry. Every clip jitters its style's parameters a little and adds smooth
per-joint noise, so a style is a distribution, not a single curve.
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np

from stylepred_jax.data.pipeline import MotionDataset, root_velocity, split_by_clip
from stylepred_jax.data.registry import register
from stylepred_jax.layout import FrameLayout, paper_layout

JOINTS = ("hips", "spine", "chest", "neck", "head",
          "l_shoulder", "l_elbow", "r_shoulder", "r_elbow",
          "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle")

# The generator's kinematic tree (metres, y up, the body facing +z, its left
# at +x): hip flexion, knee bend and spine lean are rotations about local x, as
# `generate_clip` writes them. Used for forward kinematics, plots and BVH export.
PARENTS = (-1, 0, 1, 2, 3, 2, 5, 2, 7, 0, 9, 10, 0, 12, 13)
OFFSETS = ((0, 0, 0), (0, 0.10, 0), (0, 0.20, 0), (0, 0.22, 0), (0, 0.10, 0),
           (0.18, 0.18, 0), (0, -0.28, 0), (-0.18, 0.18, 0), (0, -0.28, 0),
           (0.09, -0.05, 0), (0, -0.42, 0), (0, -0.42, 0),
           (-0.09, -0.05, 0), (0, -0.42, 0), (0, -0.42, 0))
END_SITES = {4: (0, 0.15, 0), 6: (0, -0.25, 0), 8: (0, -0.25, 0),
             11: (0, -0.05, 0.12), 14: (0, -0.05, 0.12)}
# The generator moves the root along +x while the body faces +z; `to_motion`
# turns the trajectory a quarter turn about the vertical so the figure walks
# forward (x -> z, z -> -x). Rotations are untouched.
_TRAJECTORY_TO_BODY = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


@dataclasses.dataclass(frozen=True)
class Style:
  freq: float        # gait-cycle frequency (Hz); none is 1 Hz, so a 1 s lag is never a whole cycle
  stride: float      # hip flexion amplitude (rad)
  knee: float        # knee flexion amplitude (rad)
  arm: float         # shoulder swing amplitude (rad)
  elbow: float       # mean elbow bend (rad)
  lean: float        # spine pitch offset (rad, + forward)
  head: float        # head pitch offset (rad)
  sway: float        # hip roll amplitude (rad)
  asym: float        # right/left amplitude ratio - 1
  bounce: float      # vertical root bounce (m)


STYLES: dict[str, Style] = {
    "neutral":   Style(0.80, 0.45, 0.60, 0.30, 0.25, 0.05, 0.00, 0.05, 0.00, 0.020),
    "old":       Style(0.62, 0.32, 0.45, 0.15, 0.40, 0.25, 0.15, 0.04, 0.05, 0.010),
    "proud":     Style(0.74, 0.50, 0.60, 0.40, 0.15, -0.10, -0.15, 0.06, 0.00, 0.025),
    "depressed": Style(0.66, 0.35, 0.50, 0.10, 0.20, 0.15, 0.35, 0.03, 0.00, 0.012),
    "sexy":      Style(0.84, 0.42, 0.55, 0.25, 0.30, 0.00, -0.05, 0.16, 0.00, 0.018),
    "childlike": Style(1.30, 0.50, 0.70, 0.45, 0.20, 0.05, 0.05, 0.07, 0.10, 0.040),
    "angry":     Style(1.15, 0.55, 0.65, 0.50, 0.60, 0.12, 0.08, 0.05, 0.15, 0.030),
}


def layout() -> FrameLayout:
  """Synthetic frames: [pos(3), vel(3), 15 joints x exp-map(3)] = 51-D."""
  return paper_layout(JOINTS, root_orientation_joint=0)


def skeleton(fps: float = 25.0):
  """The generator's tree as a rest-pose BVH template (`data.bvh.template`)."""
  from stylepred_jax.data import bvh
  return bvh.template(JOINTS, PARENTS, OFFSETS, END_SITES, fps)


def to_motion(frames: np.ndarray, fps: float = 25.0, frame_layout: FrameLayout | None = None):
  """Raw synthetic frames (T, D) -> a `bvh.BVHMotion` on `skeleton()`."""
  from stylepred_jax.data.stylized import from_frames
  lay = frame_layout or layout()
  f = np.array(frames, np.float64)
  pos = list(lay.root_pos)
  f[:, pos] = f[:, pos] @ _TRAJECTORY_TO_BODY.T
  return from_frames(f, lay, skeleton(fps), fps=fps)


def _smooth_noise(rng: np.random.Generator, t: np.ndarray, n: int, scale: float) -> np.ndarray:
  """Sum of a few random low-frequency sinusoids, (T, n)."""
  f = rng.uniform(0.1, 0.6, size=(4, n))
  ph = rng.uniform(0, 2 * np.pi, size=(4, n))
  a = rng.normal(0, scale / 2, size=(4, n))
  return np.einsum("kn,tkn->tn", a, np.sin(2 * np.pi * f[None] * t[:, None, None] + ph[None]))


def generate_clip(style: Style, rng: np.random.Generator, num_frames: int,
                  fps: float = 25.0, jitter: float = 0.05, noise: float = 0.02) -> np.ndarray:
  """One clip, (num_frames, 51) float32, in `layout()` order."""
  s = Style(*(v * (1.0 + jitter * rng.standard_normal()) for v in dataclasses.astuple(style)))
  t = np.arange(num_frames) / fps
  phi = 2 * np.pi * s.freq * t + rng.uniform(0, 2 * np.pi)
  left, right = 1.0, 1.0 + s.asym
  j = len(JOINTS)
  rot = np.zeros((num_frames, j, 3))
  sin, cos = np.sin, np.cos
  # Root orientation: roll sway at the step frequency, slight yaw oscillation.
  rot[:, 0, 2] = s.sway * sin(phi)
  rot[:, 0, 1] = 0.5 * s.sway * sin(phi + 0.3)
  rot[:, 1, 0] = s.lean + 0.03 * sin(2 * phi)
  rot[:, 2, 0] = 0.5 * s.lean
  rot[:, 2, 1] = -0.3 * s.sway * sin(phi)
  rot[:, 3, 0] = 0.5 * s.head
  rot[:, 4, 0] = 0.5 * s.head + 0.02 * sin(2 * phi)
  # Arms swing opposite to the legs on the same side.
  rot[:, 5, 0] = -left * s.arm * sin(phi)
  rot[:, 5, 2] = 0.15
  rot[:, 6, 0] = s.elbow + 0.3 * left * s.arm * (1 + sin(phi + 0.4))
  rot[:, 7, 0] = right * s.arm * sin(phi)
  rot[:, 7, 2] = -0.15
  rot[:, 8, 0] = s.elbow + 0.3 * right * s.arm * (1 - sin(phi - 0.4))
  # Legs: hip flexion, knee flexion in swing phase, ankle follows.
  rot[:, 9, 0] = left * s.stride * sin(phi)
  rot[:, 10, 0] = left * s.knee * np.maximum(0.0, sin(phi + 1.2)) ** 1.5 + 0.05
  rot[:, 11, 0] = -0.3 * left * s.stride * sin(phi + 0.8)
  rot[:, 12, 0] = -right * s.stride * sin(phi)
  rot[:, 13, 0] = right * s.knee * np.maximum(0.0, sin(phi + np.pi + 1.2)) ** 1.5 + 0.05
  rot[:, 14, 0] = 0.3 * right * s.stride * sin(phi + 0.8)
  rot += _smooth_noise(rng, t, j * 3, noise).reshape(num_frames, j, 3)

  speed = 2.0 * s.freq * s.stride * 0.9  # metres per second
  pos = np.stack([
      speed * t + 0.01 * sin(phi),
      0.95 + s.bounce * cos(2 * phi),
      0.03 * sin(phi) * (1 + 3 * s.sway),
  ], -1)
  vel = root_velocity(pos, fps)
  return np.concatenate([pos, vel, rot.reshape(num_frames, -1)], -1).astype(np.float32)


def generate(seed: int = 0, clips_per_style: int = 14, min_frames: int = 200,
             max_frames: int = 300, fps: float = 25.0, styles: tuple[str, ...] | None = None,
             ) -> tuple[list[np.ndarray], list[int], tuple[str, ...]]:
  """All clips: (list of (T_i, 51) arrays, style label per clip, style names)."""
  names = tuple(styles) if styles else tuple(STYLES)
  unknown = [n for n in names if n not in STYLES]
  if unknown:
    raise ValueError(f"config.data.styles: unknown synthetic style(s) {unknown}; "
                     f"expected a subset of {list(STYLES)}")
  rng = np.random.default_rng(seed)
  clips, labels = [], []
  for label, name in enumerate(names):
    for _ in range(clips_per_style):
      n = int(rng.integers(min_frames, max_frames + 1))
      clips.append(generate_clip(STYLES[name], rng, n, fps=fps))
      labels.append(label)
  return clips, labels, names


@register("synthetic")
def build(cfg) -> MotionDataset:
  """`config.data` (name = "synthetic") -> the generated dataset, split 5:1:1 by clip."""
  clips, labels, names = generate(
      seed=int(cfg.seed), clips_per_style=int(cfg.clips_per_style),
      min_frames=int(cfg.min_frames), max_frames=int(cfg.max_frames), fps=float(cfg.fps),
      styles=tuple(cfg.styles or ()) or None)
  split = split_by_clip(labels, seed=int(cfg.split_seed))
  ids = [f"{names[l]}_{i:03d}" for i, l in enumerate(labels)]
  return MotionDataset(
      name="synthetic", layout=layout(), fps=float(cfg.fps), label_names=names,
      clips={k: [clips[i] for i in v] for k, v in split.items()},
      labels={k: [labels[i] for i in v] for k, v in split.items()},
      names={k: [ids[i] for i in v] for k, v in split.items()},
      skeleton=skeleton(float(cfg.fps)),
      to_motion=functools.partial(to_motion, fps=float(cfg.fps)))
