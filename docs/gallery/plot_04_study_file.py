"""
A study file that names your own parts
======================================

``examples/my_study.toml`` compares IMFAPC with a discrete PI law on a leaky tank
under burst attacks and on a python-control system: the tank, the PI law and the
burst attack are the user's own, registered by ``examples/my_parts.py``
(:doc:`/auto_examples/my_parts`). The file names them by ``kind``; ``--import``
imports the module that registers them before the file is read. The
:doc:`/sweeps` page describes study files.

.. literalinclude:: ../../examples/my_study.toml
   :language: toml

Here the command line runs it with 3 seeds and 200 steps (the file says 5 and 300).
"""

import tempfile
from pathlib import Path

from toolbox.cli import main

examples = Path("..", "..", "examples").resolve()
out = Path(tempfile.mkdtemp(prefix="my_study-"))
code = main([
    "run", str(examples / "my_study.toml"),
    "--import", str(examples / "my_parts.py"),
    "--out", str(out), "--quiet", "--seeds", "3", "--steps", "200",
])
print("exit code", code)
print(sorted(p.name for p in out.iterdir()))

# %%
# The figures the run wrote
# -------------------------
#
# One realization of each scenario, every controller.

figures = [out / "tank_y.png", out / "lti_y.png"]
