"""stylepred_jax: stylized human motion prediction in JAX/Flax.

A reimplementation of Zhong, Hu & Xia, "Spatial-temporal modeling for
prediction of stylized human motion" (Neurocomputing 2022), with the field's
baselines and evaluation protocols. `stylepred_jax.load(workdir)` gives a
trained model as a `Predictor`; `stylepred_jax.experiment.train_and_evaluate`
runs an experiment from a config.
"""
__version__ = "0.2.0"


def load(workdir: str, which: str = "selected"):
  """A trained workdir as a `stylepred_jax.predictor.Predictor` (no dataset needed)."""
  from stylepred_jax.predictor import load as _load
  return _load(workdir, which)
