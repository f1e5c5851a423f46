"""Human3.6M in the Martinez exp-map text format (docs/data.md, docs/protocols.md).

A dataset directory holds `S{s}/{action}_{subaction}.txt`: comma-separated,
one 50 Hz frame per line, 99 values (3 global translation, 3 global rotation,
31 joint exp-maps). This module reads it (with a versioned binary cache, never
pickle), downsamples to 25 Hz by keeping even frames, appends the root
velocity for the temporal encoder, and draws the field's test windows
(Martinez `find_indices_srnn`).
"""
from __future__ import annotations

import hashlib
import os
import pathlib
from typing import Iterable

import numpy as np
from absl import logging

from stylepred_jax.data.registry import register
from stylepred_jax.data.textparse import MAX_ABS_VALUE, is_number, parse_floats, plain_table
from stylepred_jax.data.pipeline import MotionDataset, root_velocity
from stylepred_jax.errors import ConfigError, DataFileError
from stylepred_jax.layout import FrameLayout

ACTIONS = ("walking", "eating", "smoking", "discussion", "directions", "greeting", "phoning",
           "posing", "purchases", "sitting", "sittingdown", "takingphoto", "waiting",
           "walkingdog", "walkingtogether")
NUM_COLS = 99
SRNN_SEED = 1234567890
CACHE_VERSION = 1
FPS = 25.0

# The 32-joint kinematic tree of the Martinez exp-map format (parent per joint,
# rest offsets in mm, y up), as in Martinez et al.'s forward kinematics. Several
# joints have zero offsets (duplicates of their parent); plots skip those bones.
PARENTS = (-1, 0, 1, 2, 3, 4, 0, 6, 7, 8, 9, 0, 11, 12, 13, 14, 12, 16, 17, 18, 19, 20, 19, 22,
           12, 24, 25, 26, 27, 28, 27, 30)
OFFSETS_MM = (
    (0, 0, 0), (-132.948591, 0, 0), (0, -442.894612, 0), (0, -454.206447, 0),
    (0, 0, 162.767078), (0, 0, 74.999437), (132.948826, 0, 0), (0, -442.894413, 0),
    (0, -454.206590, 0), (0, 0, 162.767426), (0, 0, 74.999948), (0, 0.1, 0),
    (0, 233.383263, 0), (0, 257.077681, 0), (0, 121.134938, 0), (0, 115.002227, 0),
    (0, 257.077681, 0), (0, 151.034226, 0), (0, 278.882773, 0), (0, 251.733451, 0),
    (0, 0, 0), (0, 0, 99.999627), (0, 100.000188, 0), (0, 0, 0),
    (0, 257.077681, 0), (0, 151.031437, 0), (0, 278.892924, 0), (0, 251.728680, 0),
    (0, 0, 0), (0, 0, 99.999888), (0, 137.499922, 0), (0, 0, 0))


class H36MFileError(DataFileError):
  """A missing or malformed Human3.6M file; the message names the file (and line)."""


def parse_text(path: str | os.PathLike, fast: bool = True) -> np.ndarray:
  """Read one `{action}_{sub}.txt` file into a (T, 99) float32 array at 50 Hz.

  `fast`: a file of plain decimals is read by numpy (`textparse.plain_table`); any other,
  and every file with `fast=False`, line by line, which names the line of a fault. Same
  array either way.
  """
  path = pathlib.Path(path)
  if not path.is_file():
    raise H36MFileError(f"{path}: file not found")
  raw = path.read_bytes()
  # Legitimate variants of the same file (docs/data.md): a UTF-8 byte-order mark, CRLF or CR
  # line ends, surrounding spaces and blank lines. They parse to the same array; the BVH
  # reader accepts the same ones.
  if raw.startswith(b"\xef\xbb\xbf"):
    raw = raw[3:]
  try:
    text = raw.decode("ascii")
  except UnicodeDecodeError as e:
    line = raw[:e.start].count(b"\n") + 1
    raise H36MFileError(f"{path}, line {line}: not ASCII text (byte {raw[e.start]:#04x} at "
                        f"offset {e.start})") from None
  table = plain_table(text, NUM_COLS, ",") if fast else None
  if table is not None:
    return table.astype(np.float32)
  rows, linenos = [], []
  for lineno, line in enumerate(text.splitlines(), 1):
    line = line.strip()
    if not line:
      continue
    vals = [v.strip() for v in line.split(",")]
    if len(vals) != NUM_COLS:
      raise H36MFileError(f"{path}, line {lineno}: expected {NUM_COLS} comma-separated "
                          f"values, found {len(vals)}")
    nums = parse_floats(vals)
    if nums is None:
      bad = next(v for v in vals if not is_number(v))
      raise H36MFileError(f"{path}, line {lineno}: non-numeric value {bad!r}")
    rows.append(nums)
    linenos.append(lineno)
  if not rows:
    raise H36MFileError(f"{path}: no frames")
  arr64 = np.asarray(rows, np.float64)
  bad = ~np.isfinite(arr64).all(1) | (np.abs(arr64) >= MAX_ABS_VALUE).any(1)
  if bad.any():
    i = int(np.flatnonzero(bad)[0])
    raise H36MFileError(f"{path}, line {linenos[i]}: NaN, Inf or a value beyond the sanity "
                        f"bound |x| < {MAX_ABS_VALUE:g}")
  return arr64.astype(np.float32)


def default_cache_dir() -> str:
  return os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")),
                      "stylepred_jax", "h36m")


def _cache_path(path: pathlib.Path, cache_dir: str) -> pathlib.Path:
  st = path.stat()
  key = f"{path.resolve()}|{st.st_size}|{st.st_mtime_ns}|v{CACHE_VERSION}"
  digest = hashlib.sha1(key.encode()).hexdigest()[:16]
  return pathlib.Path(cache_dir) / f"{path.parent.name}_{path.stem}.{digest}.npy"


def load_file(path: str | os.PathLike, cache_dir: str | None = "") -> np.ndarray:
  """`parse_text` through the binary cache (`cache_dir=None` disables it).

  The cache file's name hashes the source's absolute path, size and
  modification time and the cache version, so a changed file is re-parsed.
  """
  path = pathlib.Path(path)
  if cache_dir is None:
    return parse_text(path)
  if not path.is_file():
    raise H36MFileError(f"{path}: file not found")
  cache_dir = cache_dir or default_cache_dir()
  cp = _cache_path(path, cache_dir)
  if cp.is_file():
    try:
      arr = np.load(cp, allow_pickle=False)
      if arr.ndim == 2 and arr.shape[1] == NUM_COLS and arr.dtype == np.float32 and np.isfinite(arr).all():
        return arr
    except (ValueError, OSError, EOFError):
      pass
    logging.warning("%s: corrupt cache file for %s; re-parsing", cp, path)
  arr = parse_text(path)
  os.makedirs(cache_dir, exist_ok=True)
  for stale in pathlib.Path(cache_dir).glob(f"{path.parent.name}_{path.stem}.*.npy"):
    stale.unlink()
  tmp = cp.with_suffix(f".tmp{os.getpid()}.npy")
  np.save(tmp, arr, allow_pickle=False)
  os.replace(tmp, cp)
  return arr


def downsample(x: np.ndarray) -> np.ndarray:
  """50 Hz -> 25 Hz by keeping even frame indices (Martinez)."""
  return x[0::2]


def with_root_velocity(x99: np.ndarray, fps: float = FPS) -> np.ndarray:
  """(T, 99) -> (T, 102): the Martinez columns then the root velocity (3)."""
  return np.concatenate([x99, root_velocity(x99[:, :3], fps)], 1).astype(np.float32)


def layout() -> FrameLayout:
  """Martinez 99 columns + root velocity at 99..101; root orientation not scored."""
  return FrameLayout(
      dim=NUM_COLS + 3, root_pos=(0, 1, 2), root_vel=(99, 100, 101),
      rot_columns=tuple((3 + 3 * j, 4 + 3 * j, 5 + 3 * j) for j in range(32)),
      joint_names=("root",) + tuple(f"joint{j}" for j in range(1, 32)),
      scored_joints=tuple(range(1, 32)))


def skeleton(fps: float = FPS):
  """The Martinez tree as a rest-pose BVH template (`data.bvh.template`), joints named as `layout()`."""
  from stylepred_jax.data import bvh
  return bvh.template(layout().joint_names, PARENTS, OFFSETS_MM, fps=fps)


def to_motion(frames: np.ndarray, fps: float = FPS, frame_layout: FrameLayout | None = None):
  """Raw frames (T, D) in `layout()` -> a `bvh.BVHMotion` on `skeleton()`.

  Martinez's kinematics multiply row vectors (`x_child = offset @ R_parent +
  x_parent`, `R_child = R_local @ R_parent`), i.e. column-vector FK with the
  transposed local rotations; the exp-maps are negated (R(-w) = R(w)^T) so
  the standard BVH kinematics give the same positions. Martinez's `fkl` also
  adds each joint's exp-map values (radians) to its offset (mm) and ignores the
  global translation; neither is reproduced (a < 4 mm difference per joint).
  """
  from stylepred_jax.data.stylized import from_frames
  lay = frame_layout or layout()
  f = np.array(frames, np.float64)
  idx = lay.rotation_index().reshape(-1)
  f[:, idx] = -f[:, idx]
  return from_frames(f, lay, skeleton(fps), fps=fps)


def file_path(root, subject: int, action: str, subaction: int) -> pathlib.Path:
  return pathlib.Path(root) / f"S{subject}" / f"{action}_{subaction}.txt"


def load_sequences(root, subjects: Iterable[int], actions: Iterable[str],
                   cache_dir: str | None = "", missing_ok: bool = True,
                   ) -> tuple[dict[tuple[int, str, int], np.ndarray], list[str]]:
  """All (subject, action, subaction) sequences at 25 Hz, (T, 99); and the missing files.

  A malformed file always raises; a missing one is listed (or raises when
  `missing_ok` is False).
  """
  root = pathlib.Path(root)
  if not root.is_dir():
    raise H36MFileError(f"{root}: Human3.6M dataset directory not found "
                        f"(set config.data.root to the folder holding S1, S5, ...)")
  out, missing = {}, []
  for s in subjects:
    for a in actions:
      if a not in ACTIONS:
        raise ConfigError(f"config.data.actions: unknown action {a!r}; expected some of {list(ACTIONS)}")
      for sub in (1, 2):
        p = file_path(root, s, a, sub)
        if not p.is_file():
          if not missing_ok:
            raise H36MFileError(f"{p}: file not found")
          missing.append(str(p))
          continue
        out[(s, a, sub)] = downsample(load_file(p, cache_dir))
  return out, missing


def srnn_start_indices(len1: int, len2: int, num: int = 8, seed: int = SRNN_SEED) -> list[tuple[int, int]]:
  """Martinez `find_indices_srnn`: (subaction, start) pairs, alternating 1, 2, 1, 2, ...

  One fresh `RandomState(seed)` per action; each draw is `randint(16, T - 150)`
  for the subaction's 25 Hz length T. Window = frames start .. start + 74.
  """
  rng = np.random.RandomState(seed)
  out = []
  for i in range(num):
    sub = 1 + i % 2
    t = len1 if sub == 1 else len2
    out.append((sub, int(rng.randint(16, t - 150))))
  return out


def srnn_test_windows(root, action: str, num: int = 8, subject: int = 5,
                      seed: int = SRNN_SEED, cache_dir: str | None = "",
                      with_subactions: bool = False):
  """The protocol's test windows of one action: (num, 75, 99) at 25 Hz, raw.

  `num=8` is the Martinez/SRNN protocol; `num=256` the 256-per-action variant
  (128 per subaction, the same seeded draws continued). Frames 0..49 condition,
  50..74 are the targets. `with_subactions=True` also returns each window's
  subaction (1 or 2): the independent unit a window was cut from.
  """
  seqs, missing = load_sequences(root, [subject], [action], cache_dir)
  if missing:
    raise H36MFileError(f"cannot build {action} test windows: missing {', '.join(missing)}")
  s1, s2 = seqs[(subject, action, 1)], seqs[(subject, action, 2)]
  starts = srnn_start_indices(len(s1), len(s2), num, seed)
  wins = np.stack([(s1 if sub == 1 else s2)[i:i + 75] for sub, i in starts]).astype(np.float32)
  if with_subactions:
    return wins, np.asarray([sub for sub, _ in starts], np.int32)
  return wins


def srnn_windows(dataset: MotionDataset, action: str, num: int = 8, subject: int = 5,
                 seed: int = SRNN_SEED) -> tuple[np.ndarray, np.ndarray]:
  """The protocol's windows of one action cut from `dataset`'s test clips, and their subactions.

  The same seeded windows as `srnn_test_windows`, in the dataset's frame (its
  one-hot columns included); the root velocity of each window is computed from
  the window alone, as from a window read from the files. Raises H36MFileError
  when the test split lacks either subaction of `subject`.
  """
  names = dataset.names["test"]
  found = {sub: f"S{subject}/{action}_{sub}" in names for sub in (1, 2)}
  if not all(found.values()):
    gone = [f"S{subject}/{action}_{sub}" for sub, ok in found.items() if not ok]
    raise H36MFileError(f"cannot build {action} test windows: {', '.join(gone)} not among the "
                        f"dataset's test clips (config.data.test_subjects, the files under config.data.root)")
  s1, s2 = (dataset.clips["test"][names.index(f"S{subject}/{action}_{sub}")] for sub in (1, 2))
  starts = srnn_start_indices(len(s1), len(s2), num, seed)
  lay = dataset.layout
  wins = np.stack([(s1 if sub == 1 else s2)[i:i + 75] for sub, i in starts]).astype(np.float32)
  for w in wins:
    w[:, list(lay.root_vel)] = root_velocity(w[:, list(lay.root_pos)], dataset.fps)
  return wins, np.asarray([sub for sub, _ in starts], np.int32)


@register("h36m")
def build(cfg) -> MotionDataset:
  """Action-agnostic Human3.6M: train subjects -> train clips, `val_subjects` -> val, S5 -> test."""
  if not cfg.root:
    raise ConfigError("config.data.root: set it to a Human3.6M exp-map dataset directory "
                     "(the folder holding S1, S5, ...)")
  actions = tuple(cfg.actions or ACTIONS)
  cache = cfg.cache_dir or ""
  cache = None if cache == "none" else cache
  splits = {"train": tuple(cfg.train_subjects), "val": tuple(cfg.val_subjects or ()),
            "test": tuple(cfg.test_subjects)}
  clips, labels, names, missing_all = {}, {}, {}, []
  for split, subjects in splits.items():
    seqs, missing = load_sequences(cfg.root, subjects, actions, cache)
    missing_all += missing
    keys = sorted(seqs)
    clips[split] = [with_root_velocity(seqs[k]) for k in keys]
    labels[split] = [actions.index(k[1]) for k in keys]
    names[split] = [f"S{k[0]}/{k[1]}_{k[2]}" for k in keys]
  return MotionDataset(name="h36m", layout=layout(), fps=FPS, label_names=actions,
                       clips=clips, labels=labels, names=names, missing_files=missing_all,
                       skeleton=skeleton(), to_motion=to_motion, positions=positions_m)


def joint_positions_mm(frames):
  """(..., >= 99) Martinez frames -> (..., 32, 3) joint positions in mm, root at the origin.

  The 3D protocol's kinematics (Mao et al. 2020; Guo et al. 2023, docs/protocols.md "mpjpe"):
  the global translation and root rotation are zeroed, then Martinez's tree is walked
  with *row* vectors, `R_j = R(w_j) @ R_parent`, `p_j = offset_j @ R_parent + p_parent`,
  `R(w)` being Rodrigues' matrix of joint j's exp-map (columns 3 + 3j .. 5 + 3j).
  Works on numpy (float64 stays float64) and jax arrays.
  """
  from stylepred_jax import rotations
  xp = rotations._ns(frames)
  f = xp.asarray(frames)
  lead = f.shape[:-1]
  w = f[..., 3:NUM_COLS].reshape(*lead, 32, 3)
  rot = rotations.expmap_to_rotmat(w)                      # (..., 32, 3, 3)
  off = xp.asarray(np.asarray(OFFSETS_MM), dtype=f.dtype)
  eye = xp.broadcast_to(xp.eye(3, dtype=f.dtype), lead + (3, 3))
  glob, pos = [eye], [xp.zeros(lead + (3,), f.dtype)]      # the root: rotation zeroed, at 0
  for j in range(1, 32):
    p = PARENTS[j]
    rp = glob[p]
    pos.append(xp.einsum("k,...kl->...l", off[j], rp) + pos[p])
    glob.append(rot[..., j, :, :] @ rp)
  return xp.stack(pos, -2)


def positions_m(frames) -> np.ndarray:
  """(..., 99+) raw frames -> (..., 66) positions of the 3D protocol's 22 predicted joints
  (`metrics.PREDICTED`) in metres: the input of position-space models such as siMLPe."""
  from stylepred_jax.metrics import PREDICTED
  p = np.asarray(joint_positions_mm(np.asarray(frames, np.float64)))[..., list(PREDICTED), :]
  return (p / 1000.0).reshape(*p.shape[:-2], 3 * len(PREDICTED)).astype(np.float32)
