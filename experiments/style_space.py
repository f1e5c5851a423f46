"""`python -m experiments.style_space` = `stylepred-style-space`: see `stylepred_jax/cli/style_space.py`."""
from stylepred_jax.cli.style_space import main

if __name__ == "__main__":
  main()
