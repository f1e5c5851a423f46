"""Datasets: each registered builder turns `config.data` into a `MotionDataset`."""
from stylepred_jax.data.registry import build_dataset, known_datasets, register  # noqa: F401
# The built-in datasets register themselves on import (after the registry exists).
from stylepred_jax.data import h36m, stylized, synthetic  # noqa: F401,E402
