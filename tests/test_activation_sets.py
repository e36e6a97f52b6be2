"""Activation sets: thesis Table 7.1 and custom lists, with clear errors."""

import pytest

from kth.errors import ConfigError
from kth.muscles.activation_sets import THESIS_SETS, activation_set, named_sets

QUADS = {"recfem", "vaslat", "vasmed", "vasint"}


def test_table_7_1():
    assert named_sets()[:4] == THESIS_SETS == ("passive", "set1", "set2", "set3")  # then the measured sets
    assert activation_set("passive").active() == []
    s1 = {m for m, _ in activation_set("set1").active()}
    s2 = {m for m, _ in activation_set("set2").active()}
    s3 = {m for m, _ in activation_set("set3").active()}
    assert s1 == QUADS
    assert s2 == QUADS | {"addbrev", "pect", "grac", "sart"}
    assert s3 == QUADS | {"addmag", "addlong", "sart"}
    assert all(activation_set("set3").level(m, s) == 1.0 for m in s3 for s in "rl")


def test_custom_lists_levels_and_sides():
    a = activation_set("recfem_r:0.5,vaslat")
    assert a.level("recfem", "r") == 0.5 and a.level("recfem", "l") == 0.0
    assert a.level("vaslat", "l") == 1.0
    b = activation_set({"semimem": 0.25})
    assert b.level("semimem", "r") == 0.25 == b.level("semimem", "l")


@pytest.mark.parametrize("spec,match", [
    ("set4", "unknown muscle 'set4' and no named set of that name; named sets: passive, set1, set2, set3"),
    ("recfem,vaslatt", "unknown muscle 'vaslatt'"),
    ({"recfem": 1.5}, r"activation level must be in \[0, 1\], got 1.5"),
    ({"recfem": float("nan")}, "activation level"),
    ("recfem:x", "is not a number"),
    ("", "unknown activation set"),
])
def test_bad_sets_name_the_field(spec, match):
    with pytest.raises(ConfigError, match=match):
        activation_set(spec)
