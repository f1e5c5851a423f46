"""Stylized walking from BVH (paper Table 4): the Bandai-Namco 7-style walking set by default.

Paper settings: N = 5, 10-frame past, 40-frame future at 25 Hz, and training
unrolls the whole scored horizon (K = 40); per-style error with 8 and 256
windows per style. Paper-size model:

  python -m experiments.train --config=configs/stylized_walk.py \
      --config.data.root=/path/to/bandai2-walk/data --workdir=DIR

CPU-sized variant (LSTM 256, K = 40, 3000 steps):

  python -m experiments.train --config=configs/stylized_walk.py:cpu --config.data.root=... --workdir=DIR

Writes DIR/split.json (which clip went where) and DIR/eval/results.{json,md,csv}.
Export predictions as BVH: python -m experiments.export_bvh --config=... --workdir=DIR.
Xia et al. 2015 files: --config.data.naming=xia; any other naming:
--config.data.naming='(?P<style>[a-z]+)-(?P<content>[a-z]+)-\\d+\\.bvh'.
"""
from stylepred_jax.configs.base import get_base_config, shrink_to_cpu, shrink_to_smoke


def get_config(arg: str | None = None):
  c = get_base_config()
  c.data.name = "stylized"
  c.data.root = ""
  c.data.naming = "bandai"        # bandai | xia | a regex with a (?P<style>...) group
  c.data.content = "walk"         # keep files whose content field contains this
  c.data.styles = ()              # () = every style found
  c.data.fps = 25.0
  c.data.split_seed = 0

  c.eval.protocol = "labelled"
  c.eval.past = 10
  c.eval.horizon = 40
  c.eval.windows_per_label = (8, 256)
  c.eval.batch_size = 512
  # Bandai's rest pose puts the legs near 180 degrees, where Euler angles wrap:
  # score angle differences modulo 2 pi (the H3.6M protocol does not).
  c.eval.wrap_euler = True

  c.train.unroll = 40             # the scored horizon (paper sec. 5.2.2)
  c.train.steps_per_epoch = 200
  c.train.num_epochs = 150
  c.train.checkpoint_every = 1000

  if arg == "cpu":
    shrink_to_cpu(c)
    c.train.steps_per_epoch = 0
    c.train.num_steps = 3000
  elif arg == "smoke":
    shrink_to_smoke(c)
    c.eval.windows_per_label = (4,)
  elif arg:
    raise ValueError(f"configs/stylized_walk.py: unknown config argument {arg!r}; expected 'cpu', 'smoke' or nothing")
  return c
