"""BVH motion files: a strict reader, an exact writer and forward kinematics.

`read(path)` accepts what real exporters write (channels on every joint or
only on the root, any of the six rotation orders per joint, `End Site`
blocks, tabs, CRLF, trailing spaces) and rejects what is broken with a
`BVHError` naming the file, the line and what was expected. `write` prints
every value with the shortest repr that parses back to the same float64, so
read -> write -> read is exact.
"""
from __future__ import annotations

import dataclasses
import os
from typing import Sequence

import numpy as np

from stylepred_jax import rotations
from stylepred_jax.errors import DataFileError
from stylepred_jax.data.textparse import MAX_ABS_VALUE, is_count, is_number, parse_floats, plain_table

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_ALL_CHANNELS = POSITION_CHANNELS + ROTATION_CHANNELS


class BVHError(DataFileError):
  """A malformed BVH file; the message names the file and line."""


@dataclasses.dataclass
class BVHMotion:
  """A skeleton and its motion.

  Attributes:
    joint_names: one per joint, in file (depth-first) order.
    parents: parent index per joint, -1 for the root.
    offsets: (J, 3) rest offsets from the parent.
    channels: per joint, its channel names in file order.
    end_sites: joint index -> (3,) End Site offset.
    frame_time: seconds per frame.
    values: (F, C) channel values, C = total channels, joints in order.
  """
  joint_names: list[str]
  parents: list[int]
  offsets: np.ndarray
  channels: list[tuple[str, ...]]
  end_sites: dict[int, np.ndarray]
  frame_time: float
  values: np.ndarray

  @property
  def num_frames(self) -> int:
    return int(self.values.shape[0])

  @property
  def fps(self) -> float:
    return 1.0 / self.frame_time

  def channel_offsets(self) -> list[int]:
    """Index of each joint's first channel in a row of `values`."""
    out, c = [], 0
    for ch in self.channels:
      out.append(c)
      c += len(ch)
    return out

  def rotation_order(self, j: int) -> str:
    """E.g. "ZXY" for channels Zrotation Xrotation Yrotation ('' when none)."""
    return "".join(c[0].upper() for c in self.channels[j] if c in ROTATION_CHANNELS)

  def joint_rotations(self, j: int) -> np.ndarray:
    """(F, 3) Euler angles in degrees, in `rotation_order(j)` (zeros when none)."""
    base = self.channel_offsets()[j]
    cols = [base + i for i, c in enumerate(self.channels[j]) if c in ROTATION_CHANNELS]
    if not cols:
      return np.zeros((self.num_frames, 3))
    return self.values[:, cols]

  def joint_positions_channels(self, j: int) -> np.ndarray | None:
    """(F, 3) X, Y, Z position channel values, or None when the joint has none."""
    base = self.channel_offsets()[j]
    idx = {c: base + i for i, c in enumerate(self.channels[j])}
    if not all(c in idx for c in POSITION_CHANNELS):
      return None
    return self.values[:, [idx[c] for c in POSITION_CHANNELS]]

  def local_rotmats(self) -> np.ndarray:
    """(F, J, 3, 3) local rotation matrices from the Euler channels."""
    out = np.empty((self.num_frames, len(self.joint_names), 3, 3))
    for j in range(len(self.joint_names)):
      order = self.rotation_order(j)
      if order:
        out[:, j] = rotations.euler_to_rotmat(np.deg2rad(self.joint_rotations(j)), order)
      else:
        out[:, j] = np.eye(3)
    return out

  def local_translations(self) -> np.ndarray:
    """(F, J, 3): position channels where a joint has them, else its offset."""
    out = np.broadcast_to(self.offsets, (self.num_frames,) + self.offsets.shape).copy()
    for j in range(len(self.joint_names)):
      p = self.joint_positions_channels(j)
      if p is not None:
        out[:, j] = p
    return out


def forward_kinematics(motion: BVHMotion, end_sites: bool = False) -> np.ndarray:
  """World positions of every joint, (F, J, 3), float64; with `end_sites`, the End
  Sites follow as (F, J + E, 3), in increasing joint order (as `bones` numbers them)."""
  rot = motion.local_rotmats()
  trans = motion.local_translations()
  f, j = rot.shape[:2]
  world_r = np.empty_like(rot)
  world_p = np.empty((f, j, 3))
  for k, p in enumerate(motion.parents):
    if p < 0:
      world_r[:, k] = rot[:, k]
      world_p[:, k] = trans[:, k]
    else:
      world_r[:, k] = world_r[:, p] @ rot[:, k]
      world_p[:, k] = world_p[:, p] + np.einsum("fab,fb->fa", world_r[:, p], trans[:, k])
  if not end_sites:
    return world_p
  ends = [world_p[:, k] + world_r[:, k] @ motion.end_sites[k] for k in sorted(motion.end_sites)]
  return np.concatenate([world_p] + [e[:, None] for e in ends], 1)


def template(joint_names, parents, offsets, end_sites=None, fps: float = 25.0,
             rotation_order: str = "ZXY") -> BVHMotion:
  """A one-frame rest-pose skeleton: the root with 3 position and 3 rotation channels,
  every other joint with 3 rotation channels (`rotation_order`), all values 0.

  Datasets without BVH files of their own (synthetic, Human3.6M) describe their
  kinematic tree this way, so FK, plotting and BVH export have one path.
  """
  rot = tuple(f"{a}rotation" for a in rotation_order)
  chans = [POSITION_CHANNELS + rot if p < 0 else rot for p in parents]
  offsets = np.asarray(offsets, np.float64).reshape(len(joint_names), 3)
  return BVHMotion(list(joint_names), [int(p) for p in parents], offsets, chans,
                   {int(k): np.asarray(v, np.float64) for k, v in (end_sites or {}).items()},
                   1.0 / float(fps), np.zeros((1, sum(len(c) for c in chans))))


def bones(motion: BVHMotion, end_sites: bool = False, min_length: float = 1e-9
          ) -> list[tuple[int, int]]:
  """(parent, child) pairs with a non-zero rest offset: the segments a skeleton plot draws.
  With `end_sites`, End Site k is point J + (its rank), as `forward_kinematics` orders them."""
  j = len(motion.parents)
  out = [(p, k) for k, p in enumerate(motion.parents)
         if p >= 0 and float(np.linalg.norm(motion.offsets[k])) > min_length]
  if end_sites:
    out += [(k, j + e) for e, k in enumerate(sorted(motion.end_sites))
            if float(np.linalg.norm(motion.end_sites[k])) > min_length]
  return out


# ---------------------------------------------------------------------------- reading

class _Lines:
  """The non-empty lines with their 1-based line numbers; `next` gives a line's
  whitespace-split tokens."""

  def __init__(self, text: str, path: str):
    self.path = path
    self.items = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip()]
    self.pos = 0

  def err(self, lineno: int | None, msg: str) -> BVHError:
    where = f"{self.path}, line {lineno}" if lineno else self.path
    return BVHError(f"{where}: {msg}")

  def next(self, what: str):
    if self.pos >= len(self.items):
      last = self.items[-1][0] if self.items else None
      raise self.err(last, f"unexpected end of file, expected {what}")
    lineno, line = self.items[self.pos]
    self.pos += 1
    return lineno, line.split()


def _floats(lines: _Lines, lineno: int, toks: Sequence[str], n: int, what: str) -> np.ndarray:
  if len(toks) != n:
    raise lines.err(lineno, f"expected {n} numbers for {what}, found {len(toks)}")
  vals = parse_floats(toks)
  if vals is None:
    bad = next(t for t in toks if not is_number(t))
    raise lines.err(lineno, f"non-numeric value {bad!r} in {what}")
  vals = np.asarray(vals)
  if not np.all(np.isfinite(vals)):
    raise lines.err(lineno, f"NaN or Inf in {what}")
  if np.any(np.abs(vals) >= MAX_ABS_VALUE):
    raise lines.err(lineno, f"value {float(vals[np.abs(vals) >= MAX_ABS_VALUE][0])!r} in {what} is "
                    f"beyond the sanity bound |x| < {MAX_ABS_VALUE:g}")
  return vals


MAX_DEPTH = 200          # joint nesting; real skeletons are < 30 deep


def _parse_joint(lines: _Lines, name: str, parent: int, m: dict, depth: int = 0) -> None:
  ln, toks = lines.next("'{'")
  if depth > MAX_DEPTH:
    raise lines.err(ln, f"joints nested more than {MAX_DEPTH} deep")
  if toks != ["{"]:
    raise lines.err(ln, f"expected '{{' after joint {name!r}, found {' '.join(toks)!r}")
  idx = len(m["names"])
  m["names"].append(name)
  m["parents"].append(parent)
  m["offsets"].append(np.zeros(3))
  m["channels"].append(())
  seen_offset = False
  while True:
    ln, toks = lines.next(f"'}}' closing joint {name!r}")
    key = toks[0]
    if key == "OFFSET":
      m["offsets"][idx] = _floats(lines, ln, toks[1:], 3, "OFFSET")
      seen_offset = True
    elif key == "CHANNELS":
      if len(toks) < 2 or not is_count(toks[1]):
        raise lines.err(ln, "expected 'CHANNELS <count> <names...>'")
      n = int(toks[1])
      chans = tuple(toks[2:])
      if len(chans) != n:
        raise lines.err(ln, f"CHANNELS says {n} channels but lists {len(chans)}")
      bad = [c for c in chans if c not in _ALL_CHANNELS]
      if bad:
        raise lines.err(ln, f"unknown channel {bad[0]!r}; expected one of {list(_ALL_CHANNELS)}")
      if len(set(chans)) != len(chans):
        raise lines.err(ln, "a channel is listed twice")
      nrot = sum(c in ROTATION_CHANNELS for c in chans)
      if nrot not in (0, 3):
        raise lines.err(ln, f"joint {name!r} has {nrot} rotation channels; expected 0 or 3")
      m["channels"][idx] = chans
    elif key == "JOINT":
      if len(toks) < 2:
        raise lines.err(ln, "JOINT without a name")
      _parse_joint(lines, " ".join(toks[1:]), idx, m, depth + 1)
    elif key == "End" and len(toks) >= 2 and toks[1] == "Site":
      ln2, t2 = lines.next("'{' after End Site")
      if t2 != ["{"]:
        raise lines.err(ln2, "expected '{' after End Site")
      ln3, t3 = lines.next("End Site OFFSET")
      if t3[0] != "OFFSET":
        raise lines.err(ln3, f"expected OFFSET in End Site, found {t3[0]!r}")
      m["end_sites"][idx] = _floats(lines, ln3, t3[1:], 3, "End Site OFFSET")
      ln4, t4 = lines.next("'}' closing End Site")
      if t4 != ["}"]:
        raise lines.err(ln4, f"expected '}}' closing End Site, found {' '.join(t4)!r}")
    elif key == "}":
      if not seen_offset:
        raise lines.err(ln, f"joint {name!r} has no OFFSET")
      return
    elif key in ("MOTION", "ROOT"):
      raise lines.err(ln, f"unbalanced braces: {key} before joint {name!r} was closed with '}}'")
    else:
      raise lines.err(ln, f"unexpected {key!r} in joint {name!r}")


def parse(text: str, path: str = "<string>", fast: bool = True) -> BVHMotion:
  """Parse BVH text; `path` only names the source in error messages. `fast`: a motion block
  of plain decimals is read by numpy (`textparse.plain_table`), any other block (and every
  block with `fast=False`) line by line; the same values either way."""
  lines = _Lines(text.lstrip("\ufeff"), path)
  ln, toks = lines.next("HIERARCHY")
  if toks != ["HIERARCHY"]:
    raise lines.err(ln, f"expected 'HIERARCHY', found {' '.join(toks)!r}")
  ln, toks = lines.next("ROOT")
  if toks[0] != "ROOT" or len(toks) < 2:
    raise lines.err(ln, f"expected 'ROOT <name>', found {' '.join(toks)!r}")
  m = {"names": [], "parents": [], "offsets": [], "channels": [], "end_sites": {}}
  _parse_joint(lines, " ".join(toks[1:]), -1, m)
  ln, toks = lines.next("MOTION")
  if toks == ["}"]:
    raise lines.err(ln, "unbalanced braces: '}' without a matching '{'")
  if toks[0] == "ROOT":
    raise lines.err(ln, "more than one ROOT is not supported")
  if toks != ["MOTION"]:
    raise lines.err(ln, f"expected 'MOTION', found {' '.join(toks)!r}")
  ln, toks = lines.next("'Frames: <n>'")
  if len(toks) != 2 or toks[0] != "Frames:" or not is_count(toks[1]):
    raise lines.err(ln, f"expected 'Frames: <count>', found {' '.join(toks)!r}")
  num_frames = int(toks[1])
  ln, toks = lines.next("'Frame Time: <seconds>'")
  if len(toks) != 3 or toks[:2] != ["Frame", "Time:"]:
    raise lines.err(ln, f"expected 'Frame Time: <seconds>', found {' '.join(toks)!r}")
  frame_time = float(_floats(lines, ln, toks[2:], 1, "Frame Time")[0])
  if not 1e-4 < frame_time <= 1.0:
    raise lines.err(ln, f"Frame Time must be in (1e-4, 1] seconds, got {frame_time}")
  nch = sum(len(c) for c in m["channels"])
  rows = lines.items[lines.pos:]
  if len(rows) != num_frames:
    where = rows[-1][0] if rows else ln
    raise lines.err(where, f"'Frames: {num_frames}' but the file has {len(rows)} frame rows")
  values = plain_table("\n".join(line for _, line in rows), nch, None) if rows and fast else None
  if values is None:
    values = np.empty((num_frames, nch))
    for i, (rl, line) in enumerate(rows):
      values[i] = _floats(lines, rl, line.split(), nch, f"frame {i + 1} ({nch} channels)")
  return BVHMotion(joint_names=m["names"], parents=m["parents"], offsets=np.stack(m["offsets"]),
                   channels=m["channels"], end_sites=m["end_sites"], frame_time=frame_time,
                   values=values)


def read(path: str | os.PathLike, fast: bool = True) -> BVHMotion:
  """`parse` of a BVH file (UTF-8 or ASCII, any line ends); errors name the file."""
  path = os.fspath(path)
  try:
    with open(path, "rb") as f:
      raw = f.read()
  except FileNotFoundError:
    raise BVHError(f"{path}: file not found") from None
  except OSError as e:
    raise BVHError(f"{path}: cannot read ({e.strerror})") from None
  try:
    text = raw.decode("utf-8-sig")
  except UnicodeDecodeError as e:
    line = raw[:e.start].count(b"\n") + 1
    raise BVHError(f"{path}, line {line}: not UTF-8/ASCII text (byte {raw[e.start]:#04x} at "
                   f"offset {e.start})") from None
  if "\x00" in text:
    raise BVHError(f"{path}, line {text[:text.index(chr(0))].count(chr(10)) + 1}: NUL byte "
                   f"(a binary or UTF-16 file?)")
  return parse(text.replace("\r\n", "\n").replace("\r", "\n"), path, fast)


# ---------------------------------------------------------------------------- writing

def _num(x: float) -> str:
  """Shortest text that parses back to the same float64."""
  return repr(float(x))


def format_bvh(motion: BVHMotion) -> str:
  children: dict[int, list[int]] = {}
  for k, p in enumerate(motion.parents):
    children.setdefault(p, []).append(k)
  out: list[str] = ["HIERARCHY"]

  def emit(k: int, depth: int):
    ind = "\t" * depth
    out.append(f"{ind}{'ROOT' if motion.parents[k] < 0 else 'JOINT'} {motion.joint_names[k]}")
    out.append(f"{ind}{{")
    out.append(f"{ind}\tOFFSET " + " ".join(_num(v) for v in motion.offsets[k]))
    if motion.channels[k]:
      out.append(f"{ind}\tCHANNELS {len(motion.channels[k])} " + " ".join(motion.channels[k]))
    for c in children.get(k, []):
      emit(c, depth + 1)
    if k in motion.end_sites:
      out.extend([f"{ind}\tEnd Site", f"{ind}\t{{",
                  f"{ind}\t\tOFFSET " + " ".join(_num(v) for v in motion.end_sites[k]), f"{ind}\t}}"])
    out.append(f"{ind}}}")

  roots = children.get(-1, [])
  if len(roots) != 1:
    raise ValueError(f"a BVH motion needs exactly one root joint, found {len(roots)}")
  emit(roots[0], 0)
  out += ["MOTION", f"Frames: {motion.num_frames}", f"Frame Time: {_num(motion.frame_time)}"]
  out += [" ".join(_num(v) for v in row) for row in motion.values]
  return "\n".join(out) + "\n"


def write(motion: BVHMotion, path: str | os.PathLike) -> None:
  """Write `motion` so that `read(path)` gives back the same arrays exactly.

  Joints must be in depth-first order with parents before children (as
  `read` returns them).
  """
  if any(p >= k for k, p in enumerate(motion.parents)):
    raise ValueError("write: joints must be ordered with every parent before its children")
  with open(path, "w", newline="\n") as f:
    f.write(format_bvh(motion))
