"""Tests of coast_vision.measurements: the CSV loader/validator and writer."""

from __future__ import annotations

import numpy as np
import pytest

from coast_vision.errors import DataError
from coast_vision.measurements import Measurements, load_measurements, write_measurements
from coast_vision.model import load_mechanism

GOOD = """# kappa sweep
x_t_mm,x_b_mm,x_d_mm,kappa_per_m,direction,trial
0.0,30,200,0.1,1,1
0.5,30,200,8.0,1,1

0.4,40,250,5.5,-1,2
"""


def test_load_good_file(tmp_path):
    f = tmp_path / "m.csv"
    f.write_text(GOOD)
    m = load_measurements(f)
    assert m.n == 3
    assert m.x_t_mm.tolist() == [0.0, 0.5, 0.4]
    assert m.direction.tolist() == [1, 1, -1]
    assert m.trial.tolist() == [1, 1, 2]
    assert m.kappa_std_per_m is None
    g = m.groups()
    assert list(g) == [(200.0, 30.0), (250.0, 40.0)]
    assert g[(200.0, 30.0)].tolist() == [0, 1]
    with pytest.raises(ValueError):
        m.x_t_mm[0] = 1.0  # frozen data


def test_round_trip_through_writer(tmp_path):
    rng = np.random.default_rng(1)
    m = Measurements.from_arrays(
        rng.uniform(0, 2, 10),
        40.0,
        200.0,
        rng.normal(10, 3, 10),
        direction=np.where(np.arange(10) < 5, 1, -1),
        kappa_std_per_m=0.2,
    )
    f = tmp_path / "out.csv"
    write_measurements(f, m)
    back = load_measurements(f)
    assert back.columns == (
        "x_t_mm",
        "x_b_mm",
        "x_d_mm",
        "kappa_per_m",
        "direction",
        "kappa_std_per_m",
    )
    for c in m.columns:
        assert np.array_equal(getattr(back, c), getattr(m, c))


def test_missing_and_misspelt_columns(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("x_t_mm,x_b_mm,xd_mm,kappa_per_m\n0.1,30,200,1\n")
    with pytest.raises(
        DataError,
        match=r"unknown column 'xd_mm' \(did you mean x_d_mm\?\).*"
        r"missing column\(s\) x_d_mm",
    ):
        load_measurements(f)
    f.write_text("x_t_mm,x_b_mm,kappa_per_m\n0.1,30,1\n")
    with pytest.raises(DataError, match=r"missing column\(s\) x_d_mm"):
        load_measurements(f)


def test_bad_values_are_listed_with_row_numbers(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text(
        "x_t_mm,x_b_mm,x_d_mm,kappa_per_m,direction\n"
        "0.1,30,200,1,1\n"  # row 1, line 2
        "abc,30,200,1,1\n"  # row 2: non-numeric
        "0.2,30,200,nan,1\n"  # row 3: non-finite
        "0.2,90,200,1,1\n"  # row 4: x_b past its limit
        "0.2,30,200,1,0\n"  # row 5: bad direction
        "7.0,30,200,1,-1\n"  # row 6: x_t past its limit
    )
    with pytest.raises(DataError) as exc:
        load_measurements(f)
    msg = str(exc.value)
    assert "5 problem(s)" in msg
    assert "column x_t_mm has non-numeric values: row 2 (line 3) 'abc'" in msg
    assert "column kappa_per_m has non-finite values: row 3 (line 4) 'nan'" in msg
    assert "x_b_mm outside the mechanism's x_b limits [0, 75] mm: row 4 (line 5) 90" in msg
    assert "direction must be +1 or -1 (or up / down, pull / release): row 5 (line 6) 0" in msg
    assert "x_t_mm outside the mechanism's x_t limits [0, 5] mm: row 6 (line 7) 7.0" in msg


def test_limits_can_be_changed_or_switched_off(tmp_path):
    f = tmp_path / "m.csv"
    f.write_text("x_t_mm,x_b_mm,x_d_mm,kappa_per_m\n4.5,30,200,20\n")
    assert load_measurements(f).n == 1
    tight = load_mechanism(overrides={"limits.x_t.max_mm": "4"})
    with pytest.raises(DataError, match="x_t limits"):
        load_measurements(f, limits=tight)
    with pytest.raises(DataError, match="x_t limits"):
        load_measurements(f, limits=tight.limits)
    assert load_measurements(f, limits=False).n == 1


def test_wrong_field_count_empty_and_missing_file(tmp_path):
    f = tmp_path / "m.csv"
    f.write_text("x_t_mm,x_b_mm,x_d_mm,kappa_per_m\n0.1,30,200\n")
    with pytest.raises(DataError, match=r"wrong number of fields.*row 1 \(line 2\) has 3 fields"):
        load_measurements(f)
    f.write_text("x_t_mm,x_b_mm,x_d_mm,kappa_per_m\n")
    with pytest.raises(DataError, match="no data rows"):
        load_measurements(f)
    f.write_text("")
    with pytest.raises(DataError, match="empty file"):
        load_measurements(f)
    with pytest.raises(DataError, match="no such measurement file"):
        load_measurements(tmp_path / "nope.csv")


def test_mapping_input_and_from_arrays_validation():
    m = load_measurements(
        {
            "x_t_mm": [0.1, 0.2],
            "x_b_mm": [30, 30],
            "x_d_mm": [200, 200],
            "kappa_per_m": [1.0, 2.0],
            "kappa_std_per_m": [0.2, 0.3],
        }
    )
    assert m.kappa_std_per_m.tolist() == [0.2, 0.3]
    with pytest.raises(DataError, match="kappa_std_per_m must be positive: row 2"):
        Measurements.from_arrays([0.1, 0.2], 30, 200, [1, 2], kappa_std_per_m=[0.1, 0.0])
    with pytest.raises(DataError, match="trial must hold integers: row 1"):
        Measurements.from_arrays([0.1], 30, 200, [1], trial=[1.5])
    sub = m.subset(np.array([False, True]))
    assert sub.n == 1 and sub.kappa_per_m.tolist() == [2.0]
    assert m.to_dict()["x_t_mm"] == [0.1, 0.2]


def test_direction_as_a_word(tmp_path):
    """up / down (pull / release, load / unload, any case) read as +1 / -1 (they were refused
    as non-numeric); another word is refused, naming the row and the words taken."""
    f = tmp_path / "m.csv"
    f.write_text("x_t_mm,x_b_mm,x_d_mm,kappa_per_m,direction\n"
                 "0.1,30,200,1.0,up\n0.2,30,200,2.0,Pull\n0.2,30,200,2.1,DOWN\n"
                 "0.1,30,200,1.1,releasing\n")
    assert load_measurements(f).direction.tolist() == [1, 1, -1, -1]
    f.write_text("x_t_mm,x_b_mm,x_d_mm,kappa_per_m,direction\n0.1,30,200,1.0,sideways\n")
    with pytest.raises(DataError, match=r"column direction has non-numeric values \(it takes "
                                        r"\+1 / -1, or up / down.*\): row 1 \(line 2\) "
                                        r"'sideways'"):
        load_measurements(f)
