"""Shared defaults; they live in `stylepred_jax/configs/base.py` (not launchable by itself)."""
from stylepred_jax.configs.base import *  # noqa: F401,F403
from stylepred_jax.configs.base import get_base_config, shrink_to_cpu, shrink_to_smoke  # noqa: F401
