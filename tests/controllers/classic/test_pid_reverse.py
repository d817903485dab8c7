"""PID on a reverse-acting loop (a plant of negative gain): the AMIGO gains are negative and the
back-calculation anti-windup still acts (its gain ``1 / sqrt(T_i T_d)`` is positive)."""

import control
import numpy as np

import toolbox
from toolbox.controllers import PID
from toolbox.network import Network
from toolbox.plants import ArrayReference, ControlSystemPlant

#: A lagging first-order plant with a dead time of two samples (AMIGO fits it), and its mirror.
G = control.tf([0.2], [1.0, -0.8], dt=1) * control.tf([1.0], [1.0, 0.0, 0.0], dt=1)


def _run(system, reference, low, high):
    sc = toolbox.Scenario(plant=ControlSystemPlant(control.ss(system)), reference=ArrayReference(reference),
                          network=Network(), steps=200)
    return toolbox.simulate(sc, PID(model=system, u_min=low, u_max=high), seeds=[0])


def test_a_reverse_acting_loop_is_the_mirror_of_the_direct_one_with_its_anti_windup():
    """Negating the plant and the reference negates the gains and the output and leaves the
    input as it was (kp' e' = (-kp)(-e)); a negation is exact in floating point, so the two
    runs are bit for bit mirrors, with the same bounds binding, only if the reverse loop's
    anti-windup acts as the direct one's."""
    direct, reverse = PID(model=G).gains, PID(model=-G).gains
    assert direct["kp"] > 0 and reverse["kp"] == -direct["kp"]
    assert reverse["kt"] == direct["kt"] > 0  # was 0 for the reverse loop: no anti-windup
    ref = np.r_[np.zeros(5), 2.0 * np.ones(250)]
    a = _run(G, ref, -0.3, 0.6)
    b = _run(-G, -ref, -0.3, 0.6)
    np.testing.assert_array_equal(b.u, a.u)
    np.testing.assert_array_equal(b.y, -a.y)
    assert np.isclose(a.u[0].max(), 0.6)  # the bound binds
