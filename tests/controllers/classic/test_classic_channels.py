"""PID per loop and LQI on plants of several inputs and outputs: tracking on a coupled 2 × 2
plant, one loop per channel as the single-channel law, pairings, the design, bad input."""

from __future__ import annotations

import control
import numpy as np
import pytest

import toolbox
from toolbox.controllers import LQI, PID, Controller, LQILaw, PIDLaw
from toolbox.controllers.classic.pid import amigo_gains
from toolbox.errors import ParameterError
from toolbox.network import Network, Receiver
from toolbox.plants import ArrayReference, ChannelReference, ControlSystemPlant, QuadrupleTank, SquareWave, StateSpace
from toolbox.serialization import from_dict, to_dict


def quadruple_tank(dt: float = 5.0) -> control.StateSpace:
    """The quadruple-tank process linearized at its minimum-phase operating point P-, sampled with a
    zero-order hold every ``dt`` seconds (:meth:`toolbox.plants.QuadrupleTank.linearized`, Johansson's
    eq. (2)). The outputs are the levels of the two lower tanks, each fed by one pump directly and by
    the other through an upper tank: coupled, diagonally dominant (relative gain 1.4 on the diagonal).
    """
    return QuadrupleTank().linearized(dt)


TANK = quadruple_tank()
STEPS = 300


def steps_scenario(plant, steps=STEPS, network=None):
    """Output 0 steps to 1 at k = 10, output 1 to 0.5 at k = 150 (the other output's step disturbs each)."""
    reference = ChannelReference((ArrayReference(np.r_[np.zeros(10), np.ones(steps)]),
                                  ArrayReference(np.r_[np.zeros(150), 0.5 * np.ones(steps)])))
    return toolbox.Scenario(plant=plant, reference=reference, network=network or Network(), steps=steps)


def _error(res):
    return res.y[0] - res.y_star[0]  # (steps + 1, ny)


# --------------------------------------------------------------------------- LQI
def test_lqi_tracks_steps_on_both_outputs_of_the_coupled_plant():
    res = toolbox.simulate(steps_scenario(ControlSystemPlant(TANK)), LQI(model=TANK, q_i=1.0, r=0.1), seeds=[0])
    e = _error(res)
    assert res.signals["lqi_integral"].shape == (1, STEPS + 1, 2)
    # settled on both outputs before and after the second step (measured 1.4e-10 and 1.8e-10)
    np.testing.assert_allclose(e[149], 0.0, rtol=0, atol=1e-6)
    np.testing.assert_allclose(e[STEPS], 0.0, rtol=0, atol=1e-6)
    # output 1's step moves output 0 (the coupling is real), and the integrators bring it back
    assert 1e-3 < np.abs(e[150:, 0]).max() < 0.01, np.abs(e[150:, 0]).max()  # measured 0.0029


def test_lqi_gains_of_a_mimo_model_solve_the_riccati_equations():
    from scipy.linalg import solve_discrete_are

    law = LQILaw(model=TANK, q_y=(1.0, 2.0), q_i=(0.5, 1.0), r=(0.1, 0.2), process_noise=(1.0, 0.5),
                 measurement_noise=(0.1, 0.3))
    d = law.design
    A, B, C = d["A"], d["B"], d["C"]
    n, ny, nu = 4, 2, 2
    A_a = np.block([[A, np.zeros((n, ny))], [-C, np.eye(ny)]])
    B_a = np.vstack([B, np.zeros((ny, nu))])
    Q_a = np.block([[C.T @ np.diag([1.0, 2.0]) @ C, np.zeros((n, ny))], [np.zeros((ny, n)), np.diag([0.5, 1.0])]])
    R = np.diag([0.1, 0.2])
    P = solve_discrete_are(A_a, B_a, Q_a, R)
    K = np.linalg.solve(R + B_a.T @ P @ B_a, B_a.T @ P @ A_a)
    np.testing.assert_allclose(np.hstack([d["K_x"], d["K_z"]]), K, rtol=1e-8, atol=1e-10)
    assert np.max(np.abs(np.linalg.eigvals(A_a - B_a @ K))) < 1.0
    R_n = np.diag([0.1, 0.3])
    Pe = solve_discrete_are(A.T, C.T, B @ np.diag([1.0, 0.5]) @ B.T, R_n)
    M = Pe @ C.T @ np.linalg.inv(C @ Pe @ C.T + R_n)
    np.testing.assert_allclose(d["M"], M, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(d["L"], A @ M, rtol=1e-8, atol=1e-12)


def test_lqi_saturation_holds_the_integrators_per_input():
    scenario = steps_scenario(ControlSystemPlant(TANK))
    bounded = toolbox.simulate(scenario, LQI(model=TANK, q_i=1.0, r=0.1, u_min=-1.0, u_max=(0.6, 0.5)), seeds=[0])
    free = toolbox.simulate(scenario, LQI(model=TANK, q_i=1.0, r=0.1), seeds=[0])
    assert np.nanmax(free.u[0, :, 0]) > 0.6 and np.nanmax(free.u[0, :, 1]) > 0.5  # the bounds bind ...
    assert np.all(bounded.u[0, :, 0] <= 0.6) and np.all(bounded.u[0, :, 1] <= 0.5)
    # ... and the held integrators do not wind up (largest |z| 3.18 and 1.69 bounded, 3.21 and 1.70 free):
    # the bounded loop settles (measured 2.1e-10; the inputs at rest, 0.39 and -0.02, are inside the bounds)
    z_bounded, z_free = (np.nanmax(np.abs(r.signals["lqi_integral"][0]), axis=0) for r in (bounded, free))
    assert np.all(z_bounded < 1.1 * z_free), (z_bounded, z_free)
    np.testing.assert_allclose(_error(bounded)[STEPS], 0.0, rtol=0, atol=1e-6)


# --------------------------------------------------------------------------- PID
def test_pid_per_loop_tuned_on_each_element_tracks_the_coupled_plant():
    controller = PID(model=TANK)
    for k in range(2):  # each loop's gains are the AMIGO gains of its diagonal element
        element = StateSpace(A=TANK.A, B=TANK.B[:, [k]], C=TANK.C[[k]], D=0.0, dt=TANK.dt)
        assert controller.law.gains["kp"][k] == amigo_gains(element)["kp"]
        assert controller.law.gains["ki"][k] == amigo_gains(element)["ki"]
    res = toolbox.simulate(steps_scenario(ControlSystemPlant(TANK)), controller, seeds=[0])
    e = _error(res)
    np.testing.assert_allclose(e[149], 0.0, rtol=0, atol=1e-6)  # measured 7e-9
    np.testing.assert_allclose(e[STEPS], 0.0, rtol=0, atol=1e-6)  # measured 8e-9
    assert np.abs(e[150:, 0]).max() < 0.1  # the interaction the decentralized loops let through: 0.060
    assert res.signals["pid_integral"].shape == (1, STEPS + 1, 2)


def _diagonal(*systems):
    """Single-channel LTI systems side by side: input k drives output k alone."""
    n = [s.nstates for s in systems]
    A, B, C = (np.zeros((sum(n), sum(n))), np.zeros((sum(n), len(systems))), np.zeros((len(systems), sum(n))))
    at = 0
    for k, s in enumerate(systems):
        A[at : at + n[k], at : at + n[k]], B[at : at + n[k], k], C[k, at : at + n[k]] = s.A, s.B[:, 0], s.C[0]
        at += n[k]
    return control.ss(A, B, C, 0, dt=True)


ONE = control.ss(control.tf([0.2, 0.1], [1.0, -1.1, 0.3], dt=True))
TWO = control.ss(control.tf([0.5], [1.0, -0.8], dt=True))
LOOPS = {"kp": (0.8, 0.5), "ki": (0.3, 0.2), "kd": (0.2, 0.0), "b": (0.7, 1.0), "u_min": (-0.8, -2.0),
         "u_max": (0.8, 2.0)}


def _run_on(plant, law, steps=200):
    return toolbox.simulate(steps_scenario(plant, steps), Controller(law, receiver=Receiver()), seeds=[0])


def test_pid_loops_on_a_diagonal_plant_are_the_single_channel_law_bit_for_bit():
    both = _run_on(ControlSystemPlant(_diagonal(ONE, TWO)), PIDLaw(**LOOPS))
    reference = ChannelReference((ArrayReference(np.r_[np.zeros(10), np.ones(200)]),
                                  ArrayReference(np.r_[np.zeros(150), 0.5 * np.ones(200)])))
    for k, system in enumerate((ONE, TWO)):
        scenario = toolbox.Scenario(plant=ControlSystemPlant(system), reference=reference.references[k],
                                    network=Network(), steps=200)
        alone = toolbox.simulate(scenario, Controller(PIDLaw(**{n: v[k] for n, v in LOOPS.items()}),
                                                      receiver=Receiver()), seeds=[0])
        np.testing.assert_array_equal(both.u[0, :, k], alone.u[0], err_msg=f"loop {k}")
        np.testing.assert_array_equal(both.y[0, :, k], alone.y[0], err_msg=f"loop {k}")
        np.testing.assert_array_equal(both.signals["pid_integral"][0, :, k], alone.signals["pid_integral"][0])
    assert np.max(np.abs(both.u[0, :, 0])) == pytest.approx(0.8)  # the first loop's bound is reached


def test_a_pairing_sends_each_loop_to_its_input():
    # Input 1 drives output 0 and input 0 output 1: pairing (1, 0) is the diagonal plant's run, inputs swapped.
    diagonal = _diagonal(ONE, TWO)
    crossed = control.ss(diagonal.A, diagonal.B[:, ::-1], diagonal.C, 0, dt=True)
    straight = _run_on(ControlSystemPlant(diagonal), PIDLaw(**LOOPS))
    paired = _run_on(ControlSystemPlant(crossed), PIDLaw(**LOOPS, pairing=(1, 0)))
    np.testing.assert_array_equal(paired.u[0], straight.u[0][:, ::-1])
    np.testing.assert_array_equal(paired.y[0], straight.y[0])
    as_pairs = _run_on(ControlSystemPlant(crossed), PIDLaw(**LOOPS, pairing=((0, 1), (1, 0))))
    np.testing.assert_array_equal(as_pairs.u[0], paired.u[0])


def test_a_non_square_plant_runs_with_a_pairing_and_leaves_the_spare_input_at_zero():
    diagonal = _diagonal(ONE, TWO)
    spare = np.array([[0.3], [0.0], [0.1]])  # a third input that no loop drives
    plant = ControlSystemPlant(control.ss(diagonal.A, np.hstack([diagonal.B[:, :1], spare, diagonal.B[:, 1:]]),
                                          diagonal.C, 0, dt=True))
    res = _run_on(plant, PIDLaw(**LOOPS, pairing=((0, 0), (1, 2))))
    assert res.u.shape == (1, 201, 3)
    assert np.all(res.u[0, :, 1] == 0.0)
    np.testing.assert_array_equal(res.u[0][:, [0, 2]], _run_on(ControlSystemPlant(diagonal), PIDLaw(**LOOPS)).u[0])


# --------------------------------------------------------------------------- I/O systems
def test_a_multi_channel_law_is_no_io_system_and_says_why():
    with pytest.raises(NotImplementedError, match="2 loops"):
        PID(**LOOPS).to_iosys()
    with pytest.raises(NotImplementedError, match="2 outputs and 2 inputs"):
        LQI(model=TANK).to_iosys()
    system = PID(kp=0.5, ki=0.2).to_iosys()  # gains for every loop: the single-loop system
    assert (system.ninputs, system.noutputs) == (3, 1)  # y, y_star[0], y_star[1] -> u


# --------------------------------------------------------------------------- files
@pytest.mark.parametrize("controller", [
    PID(**LOOPS, pairing=(1, 0)), PID(kp=0.5, pairing=((0, 0), (1, 2))), PID(model=StateSpace(TANK.A, TANK.B, TANK.C,
                                                                                              dt=TANK.dt)),
    LQI(model=StateSpace(TANK.A, TANK.B, TANK.C, dt=TANK.dt), q_y=(1.0, 2.0), u_max=(0.6, 0.5)),
], ids=["PID-loops", "PID-pairs", "PID-model", "LQI"])
def test_multi_channel_laws_round_trip_through_files(controller):
    back = from_dict(to_dict(controller))
    assert back == controller
    if isinstance(controller.law, PIDLaw):
        assert back.law.gains == controller.law.gains
    else:
        np.testing.assert_array_equal(back.law.design["K_z"], controller.law.design["K_z"])


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, name", [
    ({"kp": (1.0, 2.0), "ki": (0.1, 0.2, 0.3)}, "ki"),
    ({"kp": (1.0, -2.0)}, "kp[1]"),  # the entry out of range, by its index
    ({"kp": [[1.0, 2.0]]}, "kp"),
    ({"kp": ()}, "kp"),
    ({"kp": 1.0, "pairing": (0, 0)}, "pairing"),  # one input in two loops
    ({"kp": 1.0, "pairing": ((0, 1), (0, 2))}, "pairing"),  # one output in two loops
    ({"kp": 1.0, "pairing": (-1, 0)}, "pairing"),
    ({"kp": 1.0, "pairing": "01"}, "pairing"),
    ({"kp": 1.0, "pairing": ((0, 1, 2),)}, "pairing"),
    ({"kp": 1.0, "pairing": (0.5, 1)}, "pairing"),
    ({"kp": (1.0, 2.0, 3.0), "pairing": (1, 0)}, "kp"),
    ({"model": TANK, "pairing": ((0, 0), (1, 3))}, "pairing"),
    ({"kp": 1.0, "u_min": (0.0, 1.0), "u_max": (1.0, 0.5)}, "u_min"),
    ({"model": ONE, "u_max": (1.0, 2.0)}, "u_max"),  # a SISO model: one loop
])
def test_pid_refuses_bad_per_loop_values_and_pairings(kw, name):
    with pytest.raises(ParameterError) as err:
        PIDLaw(**kw)
    assert err.value.name == name


def _refused(plant, controller):
    with pytest.raises(ParameterError) as err:
        toolbox.simulate(steps_scenario(plant, 20) if plant.ny > 1 else
                         toolbox.Scenario(plant=plant, reference=SquareWave(1.0, 10.0), steps=20),
                         controller, seeds=[0])
    return err.value


@pytest.mark.parametrize("plant, controller, name, says", [
    (ControlSystemPlant(TANK), PID(kp=(1.0, 2.0, 3.0)), "kp", "a sequence of 2"),
    (ControlSystemPlant(TANK), PID(kp=1.0, pairing=(0, 2)), "pairing", "inputs in 0 ... 1"),
    (ControlSystemPlant(control.ss(TANK.A, np.hstack([TANK.B, TANK.B[:, :1]]), TANK.C, 0, dt=TANK.dt)),
     PID(kp=1.0), "pairing", "square"),
    (ControlSystemPlant(TANK), PID(model=ONE), "plant channels", "the model's 1 output(s)"),
    (ControlSystemPlant(ONE), PID(model=TANK), "plant channels", "the model's 2 output(s)"),
    (ControlSystemPlant(TANK), LQI(model=ONE), "plant channels", "the model's 1 output(s)"),
    (ControlSystemPlant(ONE), LQI(model=TANK), "plant channels", "the model's 2 output(s)"),
], ids=["gains-length", "pairing-range", "non-square", "pid-siso-model", "pid-mimo-model", "lqi-siso-model",
        "lqi-mimo-model"])
def test_a_law_that_does_not_fit_the_plant_is_refused_before_the_first_step(plant, controller, name, says):
    err = _refused(plant, controller)
    assert err.name == name and says in str(err), str(err)


@pytest.mark.parametrize("kw, name", [
    ({"q_y": (1.0, 2.0, 3.0)}, "q_y"),
    ({"r": (1.0,) * 3}, "r"),
    ({"measurement_noise": (1.0, -1.0)}, "measurement_noise[1]"),  # the entry out of range, by its index
    ({"u_min": (0.0, 0.0, 0.0)}, "u_min"),
    ({"u_min": (0.0, 1.0), "u_max": 0.5}, "u_min"),
    ({"model": control.ss(TANK.A, TANK.B, TANK.C, [[0.0, 0.1], [0.0, 0.0]], dt=TANK.dt)}, "model.D"),
])
def test_lqi_refuses_per_channel_values_of_the_wrong_length_or_range(kw, name):
    with pytest.raises(ParameterError) as err:
        LQILaw(**({"model": TANK} | kw))
    assert err.value.name == name


def test_the_multi_channel_laws_keep_the_law_contract():
    from toolbox import check_law

    check_law(PIDLaw(**LOOPS), ny=2, nu=2)  # raises a ContractError naming every breach
    check_law(PIDLaw(kp=0.5, pairing=((0, 0), (1, 2))), ny=2, nu=3)
    check_law(LQILaw(model=TANK, q_i=1.0, u_max=0.5), ny=2, nu=2)
