"""A raw scan's checks word for word (``trav/io.py``): a scan of only no-returns refused by
default with its record count, the kept points float32 whatever the records' dtype, and the
column names' checks (x, y and z required, a known column named twice) naming the setting.
"""

from __future__ import annotations

import numpy as np
import pytest

from trav.errors import TravError
from trav.io import check_lidar_fields, drop_no_returns


def test_a_scan_of_only_no_returns_is_refused_unless_allowed():
    recs = np.array([[0, 0, 0, 5], [np.nan, 1, 1, 1], [np.inf, 0, 0, 0]], np.float32)
    with pytest.raises(TravError) as e:
        drop_no_returns(recs, "drive/lidar/000001.bin")
    assert str(e.value) == ("drive/lidar/000001.bin: scan has no valid points (3 records, all empty, "
                            "zero or NaN no-returns)")
    pts, keep = drop_no_returns(recs, "x.bin", allow_empty=True)
    assert pts.shape == (0, 4) and keep.tolist() == [False, False, False]


def test_the_kept_points_are_float32_whatever_the_records_dtype():
    recs = np.array([[1.0, 2.0, 3.0, np.nan], [0, 0, 0, 1], [4.0, 5.0, 6.0, 7.0]], np.float64)
    pts, keep = drop_no_returns(recs, "x.bin")
    assert pts.dtype == np.float32 and pts.flags.c_contiguous
    assert pts.tolist() == [[1, 2, 3, 0], [4, 5, 6, 7]] and keep.tolist() == [True, False, True]


def test_the_column_names_checks_name_the_setting():
    with pytest.raises(TravError) as e:
        check_lidar_fields(["x", "y", "intensity"])
    assert str(e.value) == ("lidar_fields: the scan's columns ['x', 'y', 'intensity'] lack ['z']; "
                            "name the columns of each float32 record in file order")
    with pytest.raises(TravError) as e:
        check_lidar_fields(["x", "y", "z", "y", "ring", "ring"], where="calib.yaml: lidar_fields")
    assert str(e.value) == "calib.yaml: lidar_fields: column 'y' is named twice in ['x', 'y', 'z', 'y', 'ring', 'ring']"
    # unknown columns may repeat (each is read past)
    assert check_lidar_fields(["x", "y", "z", "pad", "pad"]) == ("x", "y", "z", "pad", "pad")
