"""CSV tables of numbers: one set of rules for every file the package reads and writes."""

import numpy as np
import pytest

from quadload_drake.common.errors import InputError
from quadload_drake.common.tables import read_table, table_csv

WANTED = {"t": "t", "y": "y"}


def write(tmp_path, text):
    path = tmp_path / "table.csv"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_written_table_reads_back_to_the_last_bit(tmp_path):
    t, y = np.linspace(0.0, 1.0, 7), np.random.default_rng(0).standard_normal(7)
    values = read_table(write(tmp_path, table_csv({"t": t, "y": y})), WANTED)
    np.testing.assert_array_equal(values["t"], t)
    np.testing.assert_array_equal(values["y"], y)


def test_integer_columns_are_written_as_integers():
    assert table_csv({"t": [0.5], "stage": [2.0]}, integers=("stage",)) == "t,stage\n0.5,2\n"


def test_a_byte_order_mark_and_blank_rows_are_not_data(tmp_path):
    values = read_table(write(tmp_path, "\ufefft,y\n\n0,1\n,\n1,2\n"), WANTED, blank=("y",))
    np.testing.assert_array_equal(values["t"], [0.0, 1.0])


def test_an_empty_cell_is_nan_only_where_allowed(tmp_path):
    path = write(tmp_path, "t,y\n0,\n1,2\n")
    assert np.isnan(read_table(path, WANTED, blank=("y",))["y"][0])
    with pytest.raises(InputError, match="line 2, column 'y': an empty cell"):
        read_table(path, WANTED)


@pytest.mark.parametrize(
    "text, problem",
    [
        ("t,y\n0,1,2\n", "line 2 has 3 fields, the header has 2"),
        ("t,y\n0,x\n", "line 2, column 'y': 'x' is not a number"),
        ("t,y\n0,inf\n", "line 2, column 'y': inf is not finite"),
        ("t,t,y\n0,0,1\n", "column 't' appears twice"),
        ("t\n0\n", "column 'y' is missing"),
        ("t,y\n", "has a header but no data rows"),
    ],
)
def test_a_malformed_table_is_one_input_error_naming_the_place(tmp_path, text, problem):
    with pytest.raises(InputError, match=problem):
        read_table(write(tmp_path, text), WANTED)


def test_an_optional_column_may_be_absent(tmp_path):
    assert set(read_table(write(tmp_path, "t\n0\n"), WANTED, optional=("y",))) == {"t"}


def test_a_rounded_column_is_written_as_its_shortest_text():
    """replay's t: 0.03 s is written 0.03, not 0.029999999999999999 (17 digits)."""
    from quadload_drake.common.tables import table_csv

    text = table_csv({"t": [0.03, 0.1 + 0.2, 1 / 3], "x": [0.03, 1.0, 2.0]}, rounded={"t": 9})
    assert text.splitlines() == ["t,x", "0.03,0.029999999999999999", "0.3,1", "0.333333333,2"]
