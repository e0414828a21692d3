"""The one JSON writer: valid JSON everywhere, a figure that is not a number written as null."""

import json
import math

import numpy as np
import pytest

from rthshil.base.config import ConfigError
from rthshil.base.jsonfile import clean, compact, dumps, write_json
from rthshil.monitor.http import Response


def test_non_finite_numbers_are_null_and_numpy_values_are_plain():
    doc = {"nan": math.nan, "inf": -math.inf, "np": np.float64(0.5), "arr": np.array([1.0, np.nan]),
           "int": np.int64(3), "nested": [{"x": (math.nan, 2)}], "text": "NaN stays text", 7: True}
    text = dumps(doc)
    back = json.loads(text)  # strict: Python's parser takes NaN, JSON does not, so look at the text too
    assert "NaN" not in text.replace("NaN stays text", "") and "Infinity" not in text
    assert back == {"nan": None, "inf": None, "np": 0.5, "arr": [1.0, None], "int": 3, "nested": [{"x": [None, 2]}],
                    "text": "NaN stays text", "7": True}
    assert json.loads(compact(doc)) == back and " " not in compact({"a": [1, 2]})
    assert clean(math.nan) is None and clean(1.5) == 1.5


def test_a_file_a_folder_and_stdout(tmp_path, capsys):
    write_json(tmp_path / "sub" / "a.json", {"e": math.nan})
    assert json.loads((tmp_path / "sub" / "a.json").read_text()) == {"e": None}
    with pytest.raises(ConfigError, match="is a folder"):
        write_json(tmp_path, {})
    write_json("-", [math.inf])
    assert json.loads(capsys.readouterr().out) == [None]


def test_the_monitor_answers_a_nan_as_null_not_an_error():
    r = Response.json({"p99_us": math.nan, "replies": 3})
    assert r.status == 200 and json.loads(r.body) == {"p99_us": None, "replies": 3}
