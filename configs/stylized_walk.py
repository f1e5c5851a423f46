"""Launch entry point; the config and its documentation live in `stylepred_jax/configs/stylized_walk.py`."""
from stylepred_jax.configs.stylized_walk import __doc__, get_config  # noqa: F401
