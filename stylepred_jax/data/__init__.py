"""Datasets: each registered builder turns `config.data` into a `MotionDataset`."""
from stylepred_jax.data.registry import build_dataset, known_datasets, register  # noqa: F401
