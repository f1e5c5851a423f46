"""`python -m experiments.plot` = `stylepred-plot`: see `stylepred_jax/cli/plot.py`."""
from stylepred_jax.cli.plot import main

if __name__ == "__main__":
  main()
