"""The paper's Table 1 analogue: how different motion is within a set, by NPSS (docs/results.md).

For a set of motion sequences (Euler angles, (S, T, E)), split it randomly in
two halves and compute NPSS between them, sequence by sequence (the i-th of
one half against the i-th of the other; the paper does not say how it pairs
them), `repeats` times with fresh splits. A larger value means the set's
motions differ more in their frequency content.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from stylepred_jax import metrics
from stylepred_jax.layout import FrameLayout

PAPER_TABLE1 = {"h36m_single_action": (0.9090, 0.0439), "h36m_all_actions": (2.3146, 0.1885),
                "stylized_walking": (1.1957, 0.1014)}


def draw_sequences(clips: list[np.ndarray], num: int, length: int, seed: int,
                   labels=None, only_label: int | None = None) -> np.ndarray:
  """`num` seeded windows of `length` frames: a clip uniformly (of `only_label`), then a start."""
  rng = np.random.default_rng(seed)
  idx = [i for i, c in enumerate(clips) if len(c) >= length
         and (only_label is None or labels[i] == only_label)]
  if not idx:
    raise ValueError(f"no clip has {length} frames" + (f" with label {only_label}" if only_label is not None else ""))
  out = []
  for _ in range(num):
    c = clips[idx[int(rng.integers(len(idx)))]]
    s = int(rng.integers(0, len(c) - length + 1))
    out.append(c[s:s + length])
  return np.stack(out).astype(np.float32)


def euler(windows: np.ndarray, layout: FrameLayout) -> np.ndarray:
  import jax.numpy as jnp
  return np.asarray(metrics.to_euler(jnp.asarray(windows), layout))


def npss_between_halves(seq_euler: np.ndarray, repeats: int = 10, seed: int = 0,
                        power: str = "real") -> tuple[float, float, list]:
  """(mean, std, values) of NPSS between random halves, paired sequence by sequence."""
  rng = np.random.default_rng(seed)
  n = len(seq_euler) // 2
  vals = []
  for _ in range(repeats):
    p = rng.permutation(len(seq_euler))
    vals.append(metrics.npss(seq_euler[p[:n]], seq_euler[p[n:2 * n]], power=power))
  return float(np.mean(vals)), float(np.std(vals)), vals


def expmaps(windows: np.ndarray, layout: FrameLayout) -> np.ndarray:
  """(S, T, D) frames -> (S, T, 3J) exp-maps of the scored joints (the Euler variant's twin)."""
  idx = [c for j in layout.scored_joints for c in layout.rot_columns[j]]
  return np.asarray(windows, np.float64)[..., idx]


def sensitivity(draw, layout: FrameLayout, seeds=(0, 1, 2, 3, 4), repeats: int = 10,
                draw_50hz=None) -> dict:
  """The Table 1 value of one set under equally plausible readings of the paper.

  `draw(seed)` returns (S, T, D) 25 Hz sequences; `draw_50hz(seed)` the same at 50 Hz
  (or None). Per reading, the mean over the draws `seeds` of the mean over
  `repeats` splits, and the range over draws: 25 Hz Euler real-part power (the
  default), |FFT|^2, exp-maps instead of Euler angles, 50 Hz.
  """
  readings = {"euler, Re(FFT)^2, 25 Hz": lambda k: (euler(draw(k), layout), "real"),
              "euler, |FFT|^2, 25 Hz": lambda k: (euler(draw(k), layout), "abs"),
              "exp-map, Re(FFT)^2, 25 Hz": lambda k: (expmaps(draw(k), layout), "real")}
  if draw_50hz is not None:
    readings["euler, Re(FFT)^2, 50 Hz"] = lambda k: (euler(draw_50hz(k), layout), "real")
  out = {}
  for name, make in readings.items():
    per_draw = []
    for k in seeds:
      x, power = make(k)
      per_draw.append(npss_between_halves(x, repeats, k, power)[0])
    out[name] = {"mean": float(np.mean(per_draw)), "min": float(np.min(per_draw)),
                 "max": float(np.max(per_draw)), "per_draw": per_draw}
  return out


@dataclasses.dataclass
class Table1Data:
  """The motion sets of Table 1: H3.6M training clips (one action, all actions, and the one
  action at 50 Hz for the sensitivity study) and stylized walking clips, with their layouts."""
  h36m_clips: list
  h36m_labels: list
  action_index: int
  h36m_layout: FrameLayout
  walk_clips: list
  walk_layout: FrameLayout
  action_clips_50hz: list = dataclasses.field(default_factory=list)


def _table1_sets(d: Table1Data, num: int, length: int, seed: int):
  """The Table 1 sets as Euler sequences, and what the sensitivity study redraws."""
  one = [c for c, l in zip(d.h36m_clips, d.h36m_labels) if l == d.action_index]
  sets = {"h36m_single_action": euler(draw_sequences(d.h36m_clips, num, length, seed,
                                                     d.h36m_labels, d.action_index), d.h36m_layout),
          "h36m_all_actions": euler(draw_sequences(d.h36m_clips, num, length, seed), d.h36m_layout),
          "stylized_walking": euler(draw_sequences(d.walk_clips, num, length, seed), d.walk_layout)}
  # Bandai's rest pose puts the legs near +-180 degrees, where Euler angles wrap: the jumps
  # add spectral power no motion has. Also report NPSS on angles unwrapped over time.
  sets["stylized_walking_unwrapped"] = np.unwrap(sets["stylized_walking"], axis=1)
  redraw = {"h36m_single_action": (one, d.h36m_layout, d.action_clips_50hz),
            "h36m_all_actions": (d.h36m_clips, d.h36m_layout, None),
            "stylized_walking": (d.walk_clips, d.walk_layout, None)}
  return sets, redraw


def table1(data: Table1Data, action: str = "walking", num: int = 100, length: int = 60,
           repeats: int = 10, seed: int = 0) -> dict:
  """The paper's Table 1 analogue (NPSS between random halves), with its sensitivity study."""
  sets, redraw = _table1_sets(data, num, length, seed)
  rows = {}
  for name, e in sets.items():
    mean, std, vals = npss_between_halves(e, repeats, seed)
    rows[name] = {"mean": mean, "std": std, "values": vals,
                  "paper": list(PAPER_TABLE1.get(name.removesuffix("_unwrapped")))}

  def holds(walk):
    return rows["h36m_single_action"]["mean"] < rows[walk]["mean"] < rows["h36m_all_actions"]["mean"]

  sens = {k: sensitivity(lambda s, c=clips: draw_sequences(c, num, length, s), layout,
                         draw_50hz=(lambda s, r=raw50: draw_sequences(r, num, 2 * length, s))
                         if raw50 else None)
          for k, (clips, layout, raw50) in redraw.items()}
  return {"num": num, "length": length, "repeats": repeats, "seed": seed, "action": action,
          "pairing": "sequence by sequence", "rows": rows,
          "ordering_holds": holds("stylized_walking"),
          "ordering_holds_unwrapped": holds("stylized_walking_unwrapped"),
          "note": "H3.6M sequences from the training subjects; stylized walking from all clips",
          "sensitivity": sens}


def table1_markdown(out: dict) -> str:
  rows, sens = out["rows"], out["sensitivity"]
  md = ["| set | NPSS (here) | paper |", "|---|---|---|"]
  for k, r in rows.items():
    md.append(f"| {k} | {r['mean']:.4f} ± {r['std']:.4f} | {r['paper'][0]:.4f} ± {r['paper'][1]:.4f} |")
  md.append(f"\nOrdering single action < stylized walking < all actions holds: {out['ordering_holds']} "
            f"(with unwrapped Euler angles: {out['ordering_holds_unwrapped']})\n")
  md.append("Sensitivity (mean over 5 draws of 100 sequences, [min, max] over the draws):\n")
  md.append("| reading | " + " | ".join(sens) + " |")
  md.append("|---" * (len(sens) + 1) + "|")
  for reading in sens["h36m_single_action"]:
    cells = [f"{sens[k][reading]['mean']:.2f} [{sens[k][reading]['min']:.2f}, {sens[k][reading]['max']:.2f}]"
             if reading in sens[k] else "n/a" for k in sens]
    md.append(f"| {reading} | " + " | ".join(cells) + " |")
  return "\n".join(md)
