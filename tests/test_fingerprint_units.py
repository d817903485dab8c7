"""The fingerprint's text and hash exactly (toolbox/fingerprint.py): the canonical JSON (sorted
keys, no whitespace, ASCII escapes, floats by repr), its SHA-256, the version folded into the
fingerprint, and the place named when something cannot be fingerprinted.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from toolbox import _version
from toolbox.errors import FingerprintError
from toolbox.fingerprint import canonical_json, digest, fingerprint, fingerprint_data


def test_canonical_json_is_sorted_compact_ascii_and_keeps_float_reprs():
    """The text two equal configurations must share: a stored result is found by its hash."""
    text = canonical_json({"b": [0.1, math.inf, -math.inf, 1e-300], "a": "é±", "c": {"z": True, "y": None}})
    assert text == '{"a":"\\u00e9\\u00b1","b":[0.1,Infinity,-Infinity,1e-300],"c":{"y":null,"z":true}}'


def test_the_digest_is_the_sha256_of_the_utf8_canonical_text():
    data = {"k": [1, 2.5], "name": "a"}
    assert digest(data) == hashlib.sha256(b'{"k":[1,2.5],"name":"a"}').hexdigest()
    assert digest({"name": "a", "k": [1, 2.5]}) == digest(data)


def test_the_fingerprint_hashes_the_version_with_the_data():
    """``fingerprint(obj)`` is the digest of ``{"toolbox": version, "data": fingerprint_data(obj)}``."""
    obj = {"gain": np.float64(0.5), "window": np.arange(3)}
    data = fingerprint_data(obj)
    assert data == {"gain": 0.5, "window": [0, 1, 2]}
    text = '{"data":{"gain":0.5,"window":[0,1,2]},"toolbox":"' + _version.__version__ + '"}'
    expected = hashlib.sha256(text.encode()).hexdigest()
    assert fingerprint(obj) == expected


def test_a_callable_without_a_declared_fingerprint_is_refused_at_its_place():
    """Strict: a function cannot be told apart from another by content; the message names its
    place under ``config`` (the default) or under the name given."""
    def gain(x):
        return x

    for call in (fingerprint_data, fingerprint):
        with pytest.raises(FingerprintError) as err:
            call({"plant": {"f": gain}})
        assert str(err.value).startswith("config.plant.f: the results store cannot tell the callable ")
        with pytest.raises(FingerprintError) as err:
            call([gain], "study")
        assert str(err.value).startswith("study[0]: the results store cannot tell the callable ")
