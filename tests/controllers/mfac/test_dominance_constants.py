"""The ``"dominance"`` reset's constants ``b1``, ``b2`` (> 0) and ``alpha`` (>= 1), checked by one
function for the compact form (MFAC) and the partial and full forms: each missing or out-of-range
constant is refused by name with its whole message, a constant given to another rule is refused,
and the accepted ones are stored as floats."""

import pytest

from toolbox.controllers.mfac.compact import MFACLaw
from toolbox.controllers.mfac.forms import FullFormLaw, PartialFormLaw
from toolbox.errors import ParameterError

LAWS = [pytest.param(MFACLaw, id="compact"), pytest.param(lambda **kw: PartialFormLaw(L=2, **kw), id="partial"),
        pytest.param(lambda **kw: FullFormLaw(Ly=1, Lu=1, **kw), id="full")]
NEEDS = '(reset="dominance" needs b1, b2 and alpha)'


@pytest.mark.parametrize("make", LAWS)
@pytest.mark.parametrize("kw, name, message", [
    (dict(b2=0.5, alpha=2.0), "b1", f"invalid b1=None: expected a real number > 0 {NEEDS}"),
    (dict(b1=0.3, alpha=2.0), "b2", f"invalid b2=None: expected a real number > 0 {NEEDS}"),
    (dict(b1=0.3, b2=0.5), "alpha", f"invalid alpha=None: expected a real number >= 1 {NEEDS}"),
    (dict(b1=0.0, b2=0.5, alpha=2.0), "b1", "invalid b1=0.0: expected > 0"),
    (dict(b1=0.3, b2=-1.0, alpha=2.0), "b2", "invalid b2=-1.0: expected > 0"),
    (dict(b1=0.3, b2=0.5, alpha=0.99), "alpha", "invalid alpha=0.99: expected >= 1"),
])
def test_a_missing_or_out_of_range_constant_of_the_dominance_reset_is_refused_by_name(make, kw, name, message):
    with pytest.raises(ParameterError) as err:
        make(reset="dominance", **kw)
    assert err.value.name == name and str(err.value) == message


@pytest.mark.parametrize("make", LAWS)
@pytest.mark.parametrize("name", ["b1", "b2", "alpha"])
def test_a_dominance_constant_given_to_another_reset_rule_is_refused(make, name):
    with pytest.raises(ParameterError) as err:
        make(**{name: 2.0})
    assert err.value.name == name
    assert str(err.value) == f'invalid {name}=2.0: expected None: only reset="dominance" reads it'


@pytest.mark.parametrize("make", LAWS)
def test_the_accepted_constants_are_kept_as_floats_and_alpha_may_be_exactly_one(make):
    law = make(reset="dominance", b1=1, b2=2, alpha=1)
    assert (law.b1, law.b2, law.alpha) == (1.0, 2.0, 1.0)
    assert all(type(v) is float for v in (law.b1, law.b2, law.alpha))
