"""Human3.6M on the field's 3D scale: MPJPE in mm (protocol `mpjpe`) beside the Euler error.

The `h36m` config (train S1, 6, 7, 8, 9; S11 val; S5 test) with protocol `mpjpe`:
sets `srnn8`, `srnn256` (Euler, radians) and `mpjpe256` (3D joint error, mm; the
windows of `srnn256`, docs/protocols.md "mpjpe").

  python -m experiments.evaluate --config=configs/h36m_3d.py --config.model.name=zero_velocity \
      --config.data.root=/path/to/h3.6m/dataset --workdir=DIR

siMLPe (Guo et al., WACV 2023) with the authors' released H3.6M weights:

  python -m experiments.evaluate --config=configs/h36m_3d.py --config.model.name=simlpe \
      --config.model.simlpe.weights=/path/to/h36m_model_40000.npz \
      --config.data.root=/path/to/h3.6m/dataset --workdir=DIR

Arguments: `cpu` (the CPU-sized paper model, as `h36m:cpu`), `smoke`.
"""
from stylepred_jax.configs import h36m


def get_config(arg: str | None = None):
  c = h36m.get_config(arg)
  c.eval.protocol = "mpjpe"
  c.eval.srnn_windows = (8, 256) if arg != "smoke" else (8,)
  return c
