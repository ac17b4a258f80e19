"""Strict reading of the SDK's CSV tables (ins.csv, vo.csv): exact header, typed fields, sorted keys."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import TextIO

import numpy as np
import pandas as pd

from adfa.core.errors import UserError
from adfa.core.fileio import read_text
from adfa.data.bad_input import Problems
from adfa.data.integers import INT64_MAX, int64_problem, is_digits


def open_csv(path: Path, missing: str = "file not found") -> TextIO:
    """`path`'s text for the csv module; a UserError `"<path>: <missing>"` when there is no such file, and one
    naming the line when it is binary or not UTF-8."""
    return io.StringIO(read_text(path, missing), newline="")


KINDS = {"int": "an integer", "float": "a finite number", "nonnegative": "a finite number >= 0"}


def read_typed_csv(path: Path, types: dict[str, str], missing: str = "file not found", what: str = "rows"):
    """A CSV file with (at least) the columns of `types` (name -> "int", "float" or "nonnegative"), as a
    DataFrame of those columns (int64 / float64); a UserError names the file, and the line and column of
    the first bad value."""
    path = Path(path)
    try:
        table = pd.read_csv(open_csv(path, missing), dtype=str, keep_default_na=False, skip_blank_lines=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        raise UserError(f"{path}: not a readable CSV ({err})") from None
    absent = [c for c in types if c not in table.columns]
    if absent:
        raise UserError(f"{path}: missing column(s) {', '.join(absent)}; expected {', '.join(types)}")
    if table.empty:
        raise UserError(f"{path}: holds no {what}")
    return pd.DataFrame({name: _typed_column(path, table[name], name, kind) for name, kind in types.items()})


def _typed_column(path: Path, column: pd.Series, name: str, kind: str) -> np.ndarray:
    text = column.str.strip()
    values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
    bad = ~np.isfinite(values)
    if kind == "int":
        bad |= values != np.round(values)
    if kind == "nonnegative":
        bad |= values < 0
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise UserError(f"{path}: line {row + 2}: {name} must be {KINDS[kind]}, got {text.iloc[row]!r}")
    if kind != "int":
        return values
    # exactly, not through float64 (which rounds integers above 2**53): digits as written, "5.0" as 5
    exact = [int(t) if is_digits(t.lstrip("-")) else int(values[i]) for i, t in enumerate(text)]
    problems = [(i, p) for i, n in enumerate(exact) if (p := int64_problem(n, name, -INT64_MAX - 1))]
    if problems:
        raise UserError(f"{path}: line {problems[0][0] + 2}: {problems[0][1]}")
    return np.array(exact, dtype=np.int64)


def read_table(path: Path, columns: tuple[str, ...], problems: Problems, *, int_columns: tuple[str, ...],
               text_columns: tuple[str, ...] = (), what: str) -> tuple[pd.DataFrame, np.ndarray]:
    """(rows, their 1-based line numbers) of a CSV file whose header must be exactly `columns`; the first
    column is the sort key.

    A wrong header is always an error; a bad row (field count, numbers, a key not after the previous one)
    goes to `problems` and is left out. `what` names the table in messages ("the 15 RobotCar INS columns").
    """
    with open_csv(path) as handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None or tuple(h.strip() for h in header) != columns:
            raise UserError(f"{path}: line 1: wrong header; expected {what} {','.join(columns)}, "
                            f"got {','.join(header or [])!r}")
        rows: list[list] = []
        lines: list[int] = []
        last = None
        for number, fields in enumerate(reader, start=2):
            if not fields:
                continue
            row = _parse_row(fields, columns, int_columns, text_columns)
            if isinstance(row, str):
                key = int(fields[0]) if is_digits(fields[0].strip()) else -1
                key = key if int64_problem(key, columns[0]) is None else -1
                problems.report(key, f"{path}: line {number}: {row}")
                continue
            if last is not None and row[0] <= last:
                kind = "duplicated" if row[0] == last else "unsorted"
                problems.report(row[0], f"{path}: line {number}: {kind} timestamp {row[0]} (previous {last})")
                continue
            last = row[0]
            rows.append(row)
            lines.append(number)
    if not rows:
        raise UserError(f"{path}: no data rows")
    frame = pd.DataFrame(rows, columns=list(columns))
    for name in int_columns:
        frame[name] = frame[name].astype(np.int64)
    return frame, np.array(lines, dtype=np.int64)


def _parse_row(fields: list[str], columns, int_columns, text_columns) -> list | str:
    """The typed row, or a message saying what is wrong with it."""
    if len(fields) != len(columns):
        return f"expected {len(columns)} fields, got {len(fields)}"
    row: list = []
    for name, value in zip(columns, fields, strict=True):
        value = value.strip()
        if name in text_columns:
            row.append(value)
            continue
        try:
            number = int(value) if name in int_columns else float(value)
        except ValueError:
            return f"{name} is not a number: {value!r}"
        if not math.isfinite(number):
            return f"{name} is not finite: {value!r}"
        problem = int64_problem(number, name) if name in int_columns else None
        if problem:
            return problem
        row.append(number)
    return row
