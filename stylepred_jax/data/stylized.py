"""Stylized BVH motion -> the paper's frame layout (eq. 2) and back (docs/data.md).

A frame is [root position (3), root velocity (3), root orientation exp-map (3),
one local exp-map per animated joint]. The root is the first joint whose
position channels change; its position and orientation are taken in world
space (so a static parent such as Bandai's `joint_Root` folds in). Joints
whose channels never change are dropped and restored from the skeleton on the
way back. Clips are resampled to the target rate by quaternion slerp
(rotations) and linear interpolation (positions), for any source rate, and
exp-maps are kept continuous across frames (`rotations.unwrap_expmap`: no
2 pi flips, a joint that keeps spinning gets a growing angle).
"""
from __future__ import annotations

import functools
import os
import pathlib
import re
from typing import Sequence

import numpy as np

from stylepred_jax import rotations
from stylepred_jax.errors import ConfigError, DataFileError
from stylepred_jax.data import bvh
from stylepred_jax.data.registry import register
from stylepred_jax.data.pipeline import MotionDataset, root_velocity, split_by_clip
from stylepred_jax.layout import FrameLayout, paper_layout

STATIC_EPS = 1e-6

NAMING = {
    # Bandai-Namco: dataset-2_walk_active_001.bvh
    "bandai": r"dataset-\d+_(?P<content>[A-Za-z0-9-]+)_(?P<style>[A-Za-z0-9-]+)_(?P<id>\d+)\.bvh",
    # Xia et al. 2015: {style}_{...}.bvh, e.g. angry_normal walking_01.bvh
    "xia": r"(?P<style>[A-Za-z]+)_(?P<content>.+)\.bvh",
}


def _varying(x: np.ndarray) -> bool:
  return x.size > 0 and float(np.ptp(x, axis=0).max()) > STATIC_EPS


def root_joint(motion: bvh.BVHMotion, where: str = "motion") -> int:
  """The first joint whose position channels change (else the first with any)."""
  with_pos = [j for j in range(len(motion.joint_names))
              if motion.joint_positions_channels(j) is not None]
  if not with_pos:
    raise bvh.BVHError(f"{where}: no joint has position channels; cannot find the root")
  for j in with_pos:
    if _varying(motion.joint_positions_channels(j)):
      return j
  return with_pos[0]


def animated_joints(motion: bvh.BVHMotion, root: int) -> list[int]:
  """Joints below the root (in file order) whose rotation channels change."""
  below: set[int] = set()
  for k, p in enumerate(motion.parents):   # parents come before children
    if p == root or p in below:
      below.add(k)
  return [j for j in sorted(below) if motion.rotation_order(j) and _varying(motion.joint_rotations(j))]


def _world_rotmats(motion: bvh.BVHMotion, rot: np.ndarray) -> np.ndarray:
  world = np.empty_like(rot)
  for k, p in enumerate(motion.parents):
    world[:, k] = rot[:, k] if p < 0 else world[:, p] @ rot[:, k]
  return world


def _check_skeleton(motion: bvh.BVHMotion, root: int, joints: Sequence[int], where: str):
  for j in range(len(motion.joint_names)):
    if j == root:
      continue
    p = motion.joint_positions_channels(j)
    if p is not None and _varying(p):
      raise bvh.BVHError(f"{where}: joint {motion.joint_names[j]!r} has changing position "
                       f"channels; only the root's position can be represented in the layout")
  for j in range(len(motion.joint_names)):
    if j != root and j not in joints and motion.rotation_order(j) and \
        _varying(motion.joint_rotations(j)) and _is_above(motion, j, root):
      raise bvh.BVHError(f"{where}: joint {motion.joint_names[j]!r} above the root "
                       f"{motion.joint_names[root]!r} is animated; not supported")


def _is_above(motion: bvh.BVHMotion, j: int, root: int) -> bool:
  p = motion.parents[root]
  while p >= 0:
    if p == j:
      return True
    p = motion.parents[p]
  return False


def source_fps(frame_time: float) -> float:
  """1 / frame_time, snapped to a whole rate when the file printed it rounded.

  Exporters write 0.0333333 for 30 fps and 0.0083333 for 120 fps; taking
  those literally would drift the resampling grid by 1e-6 per frame.
  """
  r = 1.0 / frame_time
  return float(round(r)) if abs(r - round(r)) < 1e-4 * r else r


def _resample_times(num: int, frame_time: float, fps: float) -> np.ndarray:
  """Source-frame coordinates (fractional indices) of the target frames."""
  src = source_fps(frame_time)
  n_out = int(np.floor((num - 1) * fps / src + 1e-9)) + 1
  return np.minimum(np.arange(n_out) * (src / fps), num - 1)


def _interp_linear(x: np.ndarray, u: np.ndarray) -> np.ndarray:
  i0 = np.clip(np.floor(u).astype(int), 0, len(x) - 1)
  i1 = np.minimum(i0 + 1, len(x) - 1)
  t = (u - i0)[:, None]
  return x[i0] * (1 - t) + x[i1] * t


def _resample_quats(q: np.ndarray, u: np.ndarray) -> np.ndarray:
  """(F, J, 4) -> (T, J, 4) by slerp at fractional source indices u."""
  i0 = np.clip(np.floor(u).astype(int), 0, len(q) - 1)
  i1 = np.minimum(i0 + 1, len(q) - 1)
  t = np.broadcast_to((u - i0)[:, None], (len(u), q.shape[1]))
  return rotations.quat_slerp(q[i0], q[i1], t)


def to_frames(motion: bvh.BVHMotion, fps: float = 25.0, joints: Sequence[int] | None = None,
              dtype=np.float32, where: str = "motion") -> tuple[np.ndarray, FrameLayout]:
  """A BVH motion as (T, 6 + 3 + 3 * len(joints)) frames at `fps`, and their layout.

  `joints` (indices into the skeleton) fixes which joints are kept, so all
  clips of a dataset share one layout; by default the animated joints of
  this clip. Root velocity is the finite difference at `fps`.
  """
  root = root_joint(motion, where)
  joints = list(animated_joints(motion, root) if joints is None else joints)
  _check_skeleton(motion, root, joints, where)
  local = motion.local_rotmats()
  world = _world_rotmats(motion, local)
  pos = bvh.forward_kinematics(motion)[:, root]
  rots = np.concatenate([world[:, root:root + 1], local[:, joints]], axis=1)  # (F, 1 + J, 3, 3)
  quats = rotations.rotmat_to_quat(rots)   # slerp below takes the short arc
  u = _resample_times(motion.num_frames, motion.frame_time, fps)
  pos = _interp_linear(pos, u)
  quats = _resample_quats(quats, u)
  expmaps = rotations.unwrap_expmap(rotations.quat_to_expmap(quats))
  frames = np.concatenate([pos, root_velocity(pos, fps), expmaps.reshape(len(u), -1)], axis=1)
  names = [motion.joint_names[root]] + [motion.joint_names[j] for j in joints]
  return frames.astype(dtype), paper_layout(names, root_orientation_joint=0)


def from_frames(frames: np.ndarray, layout: FrameLayout, skeleton: bvh.BVHMotion,
                fps: float = 25.0) -> bvh.BVHMotion:
  """Frames in `layout` back to BVH channels on `skeleton`'s hierarchy.

  Columns outside the layout (e.g. a label one-hot) are ignored. Joints not
  in the layout take the skeleton's first-frame channel values;
  the root's local channels are solved from its world pose through the
  (static) joints above it. Rotations are written in each joint's own
  channel order.
  """
  frames = np.asarray(frames, np.float64)
  names = list(skeleton.joint_names)
  try:
    idx = [names.index(n) for n in layout.joint_names]
  except ValueError as e:
    raise ValueError(f"from_frames: layout joint not in the skeleton: {e}") from None
  root, joints = idx[0], idx[1:]
  t = len(frames)
  rot_idx = layout.rotation_index()
  if (rot_idx < 0).any() or any(c < 0 for c in layout.root_pos):
    raise ValueError("from_frames: the layout must be a full frame layout (no dropped columns)")
  rots = rotations.expmap_to_rotmat(frames[:, rot_idx])                          # (T, 1 + J, 3, 3)
  pos = frames[:, list(layout.root_pos)]
  tmpl = bvh.BVHMotion(skeleton.joint_names, skeleton.parents, skeleton.offsets, skeleton.channels,
                       skeleton.end_sites, skeleton.frame_time, skeleton.values[:1])
  tmpl_world_r = _world_rotmats(tmpl, tmpl.local_rotmats())[0]
  tmpl_world_p = bvh.forward_kinematics(tmpl)[0]
  values = np.repeat(skeleton.values[:1], t, axis=0)
  offs = skeleton.channel_offsets()
  local = {j: rots[:, 1 + k] for k, j in enumerate(joints)}
  p = skeleton.parents[root]
  if p >= 0:
    pr, pp = tmpl_world_r[p], tmpl_world_p[p]
    local[root] = np.einsum("ba,tbc->tac", pr, rots[:, 0])
    root_local_pos = np.einsum("ba,tb->ta", pr, pos - pp)
  else:
    local[root] = rots[:, 0]
    root_local_pos = pos
  for j, r in local.items():
    order = skeleton.rotation_order(j)
    ang = np.rad2deg(rotations.rotmat_to_euler(r, order))
    rot_cols = [c for c in skeleton.channels[j] if c in bvh.ROTATION_CHANNELS]
    for k, c in enumerate(rot_cols):
      values[:, offs[j] + skeleton.channels[j].index(c)] = ang[:, k]
  pc = {c: i for i, c in enumerate(skeleton.channels[root])}
  if not all(c in pc for c in bvh.POSITION_CHANNELS):
    raise ValueError(f"root joint {names[root]!r} has no position channels")
  for k, c in enumerate(bvh.POSITION_CHANNELS):
    values[:, offs[root] + pc[c]] = root_local_pos[:, k]
  return bvh.BVHMotion(skeleton.joint_names, skeleton.parents, skeleton.offsets, skeleton.channels,
                       skeleton.end_sites, 1.0 / fps, values)


# ---------------------------------------------------------------------------- dataset

def parse_name(name: str, pattern: str) -> dict[str, str] | None:
  m = re.fullmatch(pattern, name)
  return m.groupdict() if m else None


def list_clips(root: str | os.PathLike, naming: str, content: str | None) -> list[tuple[pathlib.Path, str]]:
  """(path, style) of every BVH file under `root` matching the naming rule and content."""
  pattern = NAMING.get(naming, naming)
  try:
    rx = re.compile(pattern)
  except re.error as e:
    raise ConfigError(f"config.data.naming: {naming!r} is neither 'bandai', 'xia' nor a valid "
                     f"regex ({e})") from None
  if "style" not in rx.groupindex:
    raise ConfigError(f"config.data.naming: the regex {pattern!r} needs a (?P<style>...) group")
  root = pathlib.Path(root)
  if not root.is_dir():
    raise ConfigError(f"config.data.root: {root} is not a directory")
  out = []
  for p in sorted(root.rglob("*.bvh")):
    g = parse_name(p.name, pattern)
    if g is None:
      continue
    if content and content.lower() not in (g.get("content") or "").lower():
      continue
    out.append((p, g["style"]))
  if not out:
    raise ConfigError(f"config.data.root: no BVH file under {root} matches naming "
                            f"{naming!r} with content {content!r}")
  return out


@register("stylized")
def build(cfg) -> MotionDataset:
  """A directory of stylized BVH clips, labelled by style, split 5:1:1 by clip per style."""
  if not cfg.root:
    raise ConfigError("config.data.root: set it to a directory of BVH files")
  clips = list_clips(cfg.root, cfg.naming, cfg.content)
  fps = float(cfg.fps)
  skip = cfg.get("on_bad_file", "error") == "skip"
  skipped: list[dict] = []

  def attempt(fn, p):
    """fn() or, with `data.on_bad_file = "skip"`, None after recording the file and reason."""
    try:
      return fn()
    except (bvh.BVHError, DataFileError) as e:
      if not skip:
        raise
      skipped.append({"file": str(p), "reason": str(e)})
      return None

  loaded = [(c, attempt(lambda p=c[0]: bvh.read(p), c[0])) for c in clips]
  clips = [c for c, m in loaded if m is not None]
  motions = [m for _, m in loaded if m is not None]
  if not motions:
    raise DataFileError(f"config.data.root: every BVH file under {cfg.root} was skipped: {skipped[:3]}")
  ref = motions[0]

  def same_skeleton(p, m):
    if m.joint_names != ref.joint_names or m.parents != ref.parents:
      raise bvh.BVHError(f"{p}: skeleton differs from {clips[0][0]} (all clips must share one)")
    return m
  kept = [(c, attempt(lambda c=c, m=m: same_skeleton(c[0], m), c[0])) for c, m in zip(clips, motions)]
  clips, motions = [c for c, m in kept if m is not None], [m for _, m in kept if m is not None]
  root = root_joint(ref, str(clips[0][0]))
  anim = sorted(set().union(*(animated_joints(m, root) for m in motions)))
  conv = [(c, attempt(lambda c=c, m=m: to_frames(m, fps, anim, where=str(c[0]))[0], c[0]))
          for c, m in zip(clips, motions)]
  clips, frames = [c for c, f in conv if f is not None], [f for _, f in conv if f is not None]
  layout = to_frames(ref, fps, anim)[1]
  styles = tuple(sorted({s for _, s in clips}))
  wanted = tuple(cfg.styles or ())
  if wanted:
    bad = [s for s in wanted if s not in styles]
    if bad:
      raise ConfigError(f"config.data.styles: {bad} not found; the files have {list(styles)}")
    styles = wanted
  keep = [i for i, (_, s) in enumerate(clips) if s in styles]
  labels = [styles.index(clips[i][1]) for i in keep]
  split = split_by_clip(labels, seed=int(cfg.split_seed))
  return MotionDataset(
      name="stylized", layout=layout, fps=fps, label_names=styles,
      clips={k: [frames[keep[i]] for i in v] for k, v in split.items()},
      labels={k: [labels[i] for i in v] for k, v in split.items()},
      names={k: [clips[keep[i]][0].name for i in v] for k, v in split.items()},
      skeleton=ref, to_motion=functools.partial(from_frames, layout=layout, skeleton=ref, fps=fps),
      skipped_files=skipped)
