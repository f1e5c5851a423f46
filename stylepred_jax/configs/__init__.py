"""The project's ml-collections configs, importable from the package.

`base` holds every default (the one place a default lives); `synthetic`,
`h36m` and `stylized_walk` are the dataset configs. The top-level
`configs/*.py` files are the launch entry points for `--config=` and re-export
these.
"""
