"""The Network (attack + quantizer) accepts its parts and names the bad one exactly.

test_network.py checks only the rejections, with the field's name somewhere in the
text; no test there builds a Network with a quantizer inside a test body, so a check
in toolbox/network/channel.py that rejected every quantizer (``or`` for ``and``) would
pass them. These build one and pin the whole message.
"""

import re

import pytest

from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, Network, NoAttack, UniformQuantizer


def test_a_network_with_an_attack_and_a_quantizer_constructs():
    n = Network(attack=BernoulliDoS(0.5), quantizer=UniformQuantizer(step=0.5, levels=7))
    assert n.attack == BernoulliDoS(0.5) and n.quantizer == UniformQuantizer(step=0.5, levels=7)
    assert Network.ideal() == Network(NoAttack(), None)


@pytest.mark.parametrize("kw, message", [
    (dict(attack="x"), "invalid network.attack='x': expected an AttackModel"),
    (dict(quantizer=1.0), "invalid network.quantizer=1.0: expected a UniformQuantizer or None"),
])
def test_bad_parts_are_rejected_with_their_exact_message(kw, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        Network(**kw)
