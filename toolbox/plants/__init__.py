"""What the controller acts on: plants, references and disturbances.

* :mod:`~toolbox.plants.base` — the :class:`Plant` contract (batched, time-major histories);
* :mod:`~toolbox.plants.benchmark` — the paper's switching plant and a cubic benchmark;
* :mod:`~toolbox.plants.book` — the MFAC book's MISO and MIMO example plants;
* :mod:`~toolbox.plants.control_system` — python-control systems as plants, and their data form;
* :mod:`~toolbox.plants.ode` — continuous-time plants, an ODE integrated over each sample;
* :mod:`~toolbox.plants.process` — the quadruple tank and do-mpc's CSTR;
* :mod:`~toolbox.plants.references` — reference trajectories ``y*(k)``;
* :mod:`~toolbox.plants.disturbances` — additive output disturbances ``d(t)``.
"""

from .base import HistoryPlant, Plant, PlantRun, start_plant
from .benchmark import CubicPlant, PaperPlant
from .book import BookExample51Plant, BookExample52Plant, BookExample53Plant, BookExample54Plant, Chap8MIMOPlant
from .control_system import ControlSystemPlant, StateSpace, TransferFunction
from .disturbances import ChannelDisturbance, Disturbance, NoDisturbance, PaperDisturbance
from .ode import ODEPlant
from .process import CSTR, QuadrupleTank
from .references import ArrayReference, ChannelReference, Constant, Reference, Sinusoid, SquareWave, Steps

__all__ = [
    "Plant",
    "PlantRun",
    "HistoryPlant",
    "start_plant",
    "PaperPlant",
    "CubicPlant",
    "BookExample51Plant",
    "BookExample52Plant",
    "BookExample53Plant",
    "BookExample54Plant",
    "Chap8MIMOPlant",
    "ControlSystemPlant",
    "ODEPlant",
    "QuadrupleTank",
    "CSTR",
    "StateSpace",
    "TransferFunction",
    "Reference",
    "SquareWave",
    "Constant",
    "Sinusoid",
    "Steps",
    "ArrayReference",
    "ChannelReference",
    "Disturbance",
    "NoDisturbance",
    "PaperDisturbance",
    "ChannelDisturbance",
]
