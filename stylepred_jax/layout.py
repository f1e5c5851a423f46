"""Frame layout: which columns of a frame vector hold what (paper eq. 2; docs/model.md).

A frame is `c_i = [root position, root velocity, joint rotations (exp-map)]`
in the paper, but datasets order and drop columns differently (H3.6M keeps
the Martinez 99-D order and appends root velocity; normalisation drops
constant dimensions). The layout is data: it is built by the dataset, reduced
by the normaliser and handed to the model through the config.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Sequence

import numpy as np

ABSENT = -1


@dataclasses.dataclass(frozen=True)
class FrameLayout:
  """Column map of one frame vector.

  Attributes:
    dim: length of the frame vector.
    root_pos: columns of the root position (absent ones are `ABSENT`).
    root_vel: columns of the root velocity.
    rot_columns: per joint, the three exp-map columns (`ABSENT` where a
      component was dropped, e.g. a constant dimension).
    joint_names: one name per joint in `rot_columns`.
    scored_joints: joints scored by the Euler-angle error (the global root
      orientation is excluded by the field's protocol).
  """
  dim: int
  root_pos: tuple[int, ...]
  root_vel: tuple[int, ...]
  rot_columns: tuple[tuple[int, int, int], ...]
  joint_names: tuple[str, ...]
  scored_joints: tuple[int, ...]

  def __post_init__(self):
    if len(self.rot_columns) != len(self.joint_names):
      raise ValueError(f"layout: {len(self.rot_columns)} rotation triplets but "
                       f"{len(self.joint_names)} joint names")
    cols = [c for c in (*self.root_pos, *self.root_vel,
                        *(c for t in self.rot_columns for c in t)) if c != ABSENT]
    if any(c < 0 or c >= self.dim for c in cols):
      raise ValueError(f"layout: column index out of range for dim={self.dim}")
    if len(set(cols)) != len(cols):
      raise ValueError("layout: a column is assigned twice")
    if any(j < 0 or j >= len(self.rot_columns) for j in self.scored_joints):
      raise ValueError("layout: scored_joints names a joint that does not exist")

  @property
  def num_joints(self) -> int:
    return len(self.rot_columns)

  @property
  def root_columns(self) -> tuple[int, ...]:
    """Root position then velocity columns that are present (temporal encoder input)."""
    return tuple(c for c in (*self.root_pos, *self.root_vel) if c != ABSENT)

  @property
  def token_joints(self) -> tuple[int, ...]:
    """Joints with at least one present rotation component (style-encoder tokens)."""
    return tuple(j for j, t in enumerate(self.rot_columns) if any(c != ABSENT for c in t))

  def select(self, kept: Sequence[int]) -> "FrameLayout":
    """The layout of `frame[..., kept]`: columns renumbered, dropped ones ABSENT."""
    kept = [int(k) for k in kept]
    new = {old: i for i, old in enumerate(kept)}
    m = lambda c: new.get(c, ABSENT) if c != ABSENT else ABSENT
    return FrameLayout(
        dim=len(kept),
        root_pos=tuple(m(c) for c in self.root_pos),
        root_vel=tuple(m(c) for c in self.root_vel),
        rot_columns=tuple(tuple(m(c) for c in t) for t in self.rot_columns),
        joint_names=self.joint_names,
        scored_joints=self.scored_joints)

  def rotation_index(self) -> np.ndarray:
    """(J, 3) int array of rotation columns (ABSENT kept)."""
    return np.asarray(self.rot_columns, dtype=np.int32).reshape(-1, 3)

  def to_dict(self) -> dict[str, Any]:
    return dict(dim=self.dim, root_pos=list(self.root_pos), root_vel=list(self.root_vel),
                rot_columns=[list(t) for t in self.rot_columns],
                joint_names=list(self.joint_names), scored_joints=list(self.scored_joints))

  @classmethod
  def from_dict(cls, d: Mapping[str, Any]) -> "FrameLayout":
    return cls(dim=int(d["dim"]), root_pos=tuple(d["root_pos"]), root_vel=tuple(d["root_vel"]),
               rot_columns=tuple(tuple(t) for t in d["rot_columns"]),
               joint_names=tuple(d["joint_names"]), scored_joints=tuple(d["scored_joints"]))


def paper_layout(joint_names: Sequence[str], root_orientation_joint: int | None = 0) -> FrameLayout:
  """The paper's order (eq. 2): [pos(3), vel(3), rot(3 per joint)]."""
  j = len(joint_names)
  return FrameLayout(
      dim=6 + 3 * j, root_pos=(0, 1, 2), root_vel=(3, 4, 5),
      rot_columns=tuple((6 + 3 * i, 7 + 3 * i, 8 + 3 * i) for i in range(j)),
      joint_names=tuple(joint_names),
      scored_joints=tuple(i for i in range(j) if i != root_orientation_joint))


def check_layout_matches(config_layout: Mapping[str, Any], layout: FrameLayout,
                         dataset: str) -> None:
  """Fail fast when `config.data.layout.*` disagrees with the dataset's layout."""
  for key, actual in (("dim", layout.dim), ("num_joints", layout.num_joints)):
    want = config_layout.get(key)
    if want is not None and int(want) != actual:
      raise ValueError(f"config.data.layout.{key}={want} does not match dataset "
                       f"{dataset!r}, whose frames have {key}={actual}")
