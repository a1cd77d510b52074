"""Model files: the shipped cases load, and user mistakes give `file: key: message` errors."""

from __future__ import annotations

import math

import pytest

from mskqp import ModelError, load_case
from mskqp import shipped_cases
from support import case_text

CASE1 = case_text("case1")


def test_shipped_cases_are_the_five_benchmark_cases():
    assert shipped_cases() == ["case1", "case2", "case3", "case4", "case5"]
    names = {c: [m.name for m in load_case(c).model.mtus] for c in shipped_cases()}
    assert names["case1"] == names["case2"] == ["F", "E"]
    assert names["case3"] == names["case4"] == ["F_Med", "E_Med", "F_Lat", "E_Lat"]
    assert names["case5"] == ["F1", "E1", "F2", "E2", "E12"]


# the benchmark description's Table 5: F0 (N) and l_ref (m) of every MTU
CASES_1_2 = {"F": (100.0, 1.100), "E": (100.0, 1.050)}
CASES_3_4 = {"F_Med": (100.0, 1.150), "E_Med": (25.0, 1.100), "F_Lat": (50.0, 1.100),
             "E_Lat": (50.0, 1.100)}
TABLE_5 = {"case1": CASES_1_2, "case2": CASES_1_2, "case3": CASES_3_4, "case4": CASES_3_4,
           "case5": {"F1": (100.0, 1.100), "E1": (100.0, 1.050), "F2": (100.0, 0.900),
                     "E2": (100.0, 0.900), "E12": (100.0, 1.075)}}


def test_mtu_parameters_follow_the_benchmark_rules():
    # l0 = l_ref/4, l_s = 3 l_ref/4, α0 = 10° (the description); v0 = 10 l0 per second
    # (formulation.md, adopted)
    for name, table in TABLE_5.items():
        mtus = {m.name: m for m in load_case(name).model.mtus}
        assert list(mtus) == list(table)
        for mtu, (F0, l_ref) in table.items():
            m = mtus[mtu]
            assert m.F0 == F0
            assert (m.l0, m.l_s) == pytest.approx((l_ref / 4, 3 * l_ref / 4), abs=1e-15)
            assert m.alpha0 == pytest.approx(math.radians(10.0), abs=1e-15)
            assert m.v0 == pytest.approx(2.5 * l_ref, abs=1e-15)
    flexor = load_case("case1").model.mtus[0]  # by hand: 1.1/4, 3·1.1/4, 10·0.275 m/s
    assert (flexor.l0, flexor.l_s, flexor.v0) == pytest.approx((0.275, 0.825, 2.75), abs=1e-15)


def test_case_from_a_path_is_the_same_as_by_name(tmp_path):
    copy = tmp_path / "mine.toml"
    copy.write_text(CASE1)
    assert load_case(copy).model.mtus == load_case("case1").model.mtus


def _error(tmp_path, text: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelError) as exc:
        load_case(path)
    message = str(exc.value)
    assert message.startswith(str(path) + ":"), message
    return message


@pytest.mark.parametrize("old, new, expected", [
    ('mass = 1.0  ', 'mass = -1.0  ', "bodies.body1.mass: must be positive"),
    ('mass = 1.0  ', 'mass = "heavy"  ', "bodies.body1.mass: must be a number, got a string"),
    ('mass = 1.0  ', 'mass = nan  ', "bodies.body1.mass: must be a finite number"),
    ('mass = 1.0  ', 'mas = 1.0  ', "bodies.body1.mas: unknown key (did you mean 'mass'?)"),
    ('mass = 1.0  ', '#', "bodies.body1.mass: missing required key"),
    ('inertia = [0.08333333333333333, 0.08333333333333333, 3.125e-4]',
     'inertia = [0.5, 0.1, 0.1]', "triangle inequality"),
    ('body2 = "body2"', 'body2 = "bodyX"', "no body named 'bodyX'"),
    ('name = "body2"', 'name = "body1"', "duplicate name 'body1'"),
    ('{ body = "body2", local = [0.075, 0.0, 0.400] }',
     '{ body = "body1", local = [0.075, 0.0, 0.500] }', "coincides with points[0]"),
    ('type = "revolute"', 'type = "prismatic"', "unknown joint type 'prismatic'"),
    ('law = "sine"', 'law = "cosine"', "unknown law 'cosine'"),
    ('rate = 100.0', 'rate = 0.0', "analysis.rate: must be positive"),
])
def test_each_mistake_names_file_key_and_problem(tmp_path, old, new, expected):
    assert CASE1.count(old) >= 1
    assert expected in _error(tmp_path, CASE1.replace(old, new, 1))


def test_malformed_toml_reports_the_line(tmp_path):
    message = _error(tmp_path, CASE1.replace('mass = 1.0', 'mass = = 1.0', 1))
    assert "malformed TOML" in message and "line" in message


def test_unknown_shipped_name_lists_the_shipped_cases():
    with pytest.raises(ModelError, match="shipped cases: case1, case2"):
        load_case("case9")
