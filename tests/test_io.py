"""auv_current_env.io: the JSON cleaner (the file readers' tests are in tests/reliability/test_hostile_files.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from auv_current_env.io import json_ready


def test_json_ready_writes_standard_json():
    value = {"a": [np.float64(1.5), np.float32(np.nan), (np.int64(2), math.inf)], "b": np.array([-math.inf, 0.5]),
             "c": np.bool_(True), "d": "text", "e": None}
    assert json_ready(value) == {"a": [1.5, None, [2, "inf"]], "b": ["-inf", 0.5], "c": True, "d": "text",
                                 "e": None}
    assert json_ready(value, infinity=None)["b"] == [None, 0.5]
    json.dumps(json_ready(value), allow_nan=False)  # raises on any NaN or infinity left
    with pytest.raises(ValueError, match="infinity must be 'string' or None"):
        json_ready(1.0, infinity="null")
