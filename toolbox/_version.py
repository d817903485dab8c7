"""The toolbox's version and the name it is distributed under (the import name is ``toolbox``)."""

#: Read by the build (``pyproject.toml``) and by ``python -m toolbox --version``.
__version__ = "0.1.0"
#: The distribution name on the package index.
DISTRIBUTION = "mfapc-toolbox"
