"""`gps/ins.csv` and `vo/vo.csv`: the SDK's pose tables, checked line by line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from adfa.data.bad_input import Problems
from adfa.data.csv_table import read_table
from adfa.data.layout import INS_COLUMNS, VO_COLUMNS


def read_ins(path: Path, problems: Problems) -> tuple[pd.DataFrame, np.ndarray]:
    """(ins.csv rows, their line numbers): timestamp int64 us, metres, radians; ins_status, utm_zone text."""
    return read_table(path, INS_COLUMNS, problems, int_columns=("timestamp",),
                      text_columns=("ins_status", "utm_zone"), what="the 15 RobotCar INS columns")


def read_vo(path: Path, problems: Problems) -> tuple[pd.DataFrame, np.ndarray]:
    """(vo.csv rows, their line numbers): relative poses of consecutive frames, sorted by source timestamp."""
    return read_table(path, VO_COLUMNS, problems, int_columns=("source_timestamp", "destination_timestamp"),
                      what="the RobotCar VO columns")
