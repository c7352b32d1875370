"""FMU-level tests of the plant: errors reach the host as logged messages and FMI statuses."""
import math

import pytest

from fltrack.testing import FmuRunner, refused_initialization

DISCARD = 2


def test_bad_mass_is_logged_and_the_fmu_refuses_to_step(fmus):
    r = FmuRunner(fmus["plant"], "bad_mass")
    r.init(M=-1.0)
    msgs = " ".join(m for _, m in r.messages("error"))
    assert "parameter 'M'" in msgs and "mass must be > 0" in msgs
    assert r.step(0.01) == DISCARD
    assert r.terminated() == (0, True)
    r.free()


@pytest.mark.parametrize("values, words", [
    ({"I[1,2]": 5.0}, ["parameter 'I'", "not positive definite"]),
    ({"R0[1,1]": 0.5}, ["parameter 'R0'", "not orthonormal"]),
    ({"max_substep": -1.0}, ["parameter 'max_substep'", "must be > 0"]),
])
def test_bad_parameters_are_named(fmus, values, words):
    msgs, status, _ = refused_initialization(fmus["plant"], values, "bad_param")
    assert all(w in msgs for w in words), msgs
    assert status == DISCARD


def test_nan_and_inf_inputs_are_named_and_not_stored(fmus):
    r = FmuRunner(fmus["plant"], "nan_input")
    assert r.init() == [0, 0, 0]
    assert r.step(0.01) == 0
    assert r.set_many({"thrust": math.nan, "torque_body[2]": math.inf}) == [0, 0]
    msgs = [m for _, m in r.messages("error")]
    assert any("input 'thrust' = nan is not finite" in m for m in msgs)
    assert any("input 'torque_body[2]' = inf is not finite" in m for m in msgs)
    assert r.step(0.01) == DISCARD
    assert all(math.isfinite(v) for v in r.get("o_world[1]", "o_world[3]", "R[3,3]"))
    r.free()


def test_setting_an_output_or_a_fixed_parameter_after_initialization(fmus):
    r = FmuRunner(fmus["plant"], "bad_set")
    r.init()
    r.set_many({"M": 3.0})
    assert any("parameter 'M' is fixed" in m for _, m in r.messages("error"))
    r2 = FmuRunner(fmus["plant"], "bad_set2")
    r2.init()
    r2.set_many({"o_world[1]": 3.0})
    assert any("'o_world[1]' is an output" in m for _, m in r2.messages("error"))
    r.free()
    r2.free()


def test_non_positive_step_size(fmus):
    r = FmuRunner(fmus["plant"], "bad_step")
    r.init()
    assert r.step(0.0) == DISCARD
    assert any("step size must be > 0" in m for _, m in r.messages("error"))
    r.free()


def test_divergence_is_reported_with_time(fmus):
    r = FmuRunner(fmus["plant"], "diverge")
    r.init()
    r.set_many({"torque_body[1]": 1e300, "torque_body[2]": 1e300})
    assert r.step(1.0) == DISCARD
    assert any("diverged" in m or "non-finite" in m for _, m in r.messages("error"))
    assert all(math.isfinite(v) for v in r.get("Omega_body[1]", "o_world[3]"))
    r.free()


def test_a_percent_sign_in_a_message_is_not_a_printf_format(fmus):
    """The binary passes messages to the host logger as printf format strings."""
    r = FmuRunner(fmus["plant"], "percent")
    r.init(**{"M": -5.0})
    assert all("%" not in m or "%%" not in m for _, m in r.messages("error"))
    r.free()
