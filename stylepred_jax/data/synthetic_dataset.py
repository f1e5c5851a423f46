"""The `synthetic` dataset builder (config.data.name = "synthetic")."""
from __future__ import annotations

from stylepred_jax.data import register
from stylepred_jax.data import synthetic
from stylepred_jax.data.pipeline import MotionDataset, split_by_clip


@register("synthetic")
def build(cfg) -> MotionDataset:
  clips, labels, names = synthetic.generate(
      seed=cfg.get("seed", 0), clips_per_style=cfg.get("clips_per_style", 14),
      min_frames=cfg.get("min_frames", 200), max_frames=cfg.get("max_frames", 300),
      fps=cfg.get("fps", 25.0), styles=tuple(cfg.get("styles", ()) or ()) or None)
  split = split_by_clip(labels, seed=cfg.get("split_seed", 0))
  ids = [f"{names[l]}_{i:03d}" for i, l in enumerate(labels)]
  return MotionDataset(
      name="synthetic", layout=synthetic.layout(), fps=cfg.get("fps", 25.0), label_names=names,
      clips={k: [clips[i] for i in v] for k, v in split.items()},
      labels={k: [labels[i] for i in v] for k, v in split.items()},
      names={k: [ids[i] for i in v] for k, v in split.items()})
