"""Numbers and matrices read at the boundary (files, requests, command lines), checked once.

Each check says what is wrong as a phrase that names the bad value and what is accepted,
e.g. "must be a finite number in (0, 1), got 2.0"; the caller puts the file and the field in
front of it and raises its own error class (ScenarioError, ConfigError, ...), so that every
message reads "<file>: <field> <phrase>" whoever checks.
"""
from __future__ import annotations

import math

import numpy as np


def is_number(value) -> bool:
    """Whether `value` is a real number (an int or a float, numpy's integers and floats
    included), and not a bool (True is an int to Python, not a number to a file's reader).

    Examples
    --------
    >>> is_number(2), is_number(0.5), is_number(True), is_number('1')
    (True, True, False, False)
    """
    return not isinstance(value, (bool, np.bool_)) and \
        isinstance(value, (int, float, np.integer, np.floating))


def accepted_range(low=None, high=None, low_open=False, high_open=False) -> str:
    """The bounds of a number as the messages print them: ' in (0, 1]', ' > 0', ' <= 5', or ''
    for none.

    Examples
    --------
    >>> accepted_range(0, 1, low_open=True, high_open=True), accepted_range(0), accepted_range()
    (' in (0, 1)', ' >= 0', '')
    """
    if low is not None and high is not None:
        return f' in {"(" if low_open else "["}{low}, {high}{")" if high_open else "]"}'
    if low is not None:
        return f' {">" if low_open else ">="} {low}'
    if high is not None:
        return f' {"<" if high_open else "<="} {high}'
    return ''


def number_problem(value, low=None, high=None, *, low_open=False, high_open=False,
                   integer=False) -> str | None:
    """What is wrong with `value` as a bounded number, or None when it is accepted.

    Parameters
    ----------
    value : object
        What the file or request holds.
    low, high : float, optional
        The bounds (None: unbounded on that side).
    low_open, high_open : bool
        Whether the bound itself is refused (value > low rather than value >= low).
    integer : bool
        Whether only whole numbers are accepted (2.0 counts as one).

    Returns
    -------
    str or None
        "must be a finite number<range>, got <value!r>" (integer for number when `integer`).

    Examples
    --------
    >>> number_problem(0.5, 0, 1, low_open=True, high_open=True) is None
    True
    >>> number_problem(-1, 0, low_open=True)
    'must be a finite number > 0, got -1'
    """
    ok = is_number(value) and math.isfinite(value) and \
        (not integer or float(value).is_integer())
    if ok and low is not None:
        ok = value > low if low_open else value >= low
    if ok and high is not None:
        ok = value < high if high_open else value <= high
    if ok:
        return None
    return (f'must be a finite {"integer" if integer else "number"}'
            f'{accepted_range(low, high, low_open, high_open)}, got {value!r}')


#: What matrix_problem says of a value that is no matrix of numbers at all.
NOT_NUMERIC = 'must be a numeric matrix'


def matrix_problem(value, shape=None) -> tuple[np.ndarray | None, str | None]:
    """`value` as a finite 2-D float matrix (of `shape`, when given), and what is wrong with it.

    Returns
    -------
    (array, None)
        When it is accepted.
    (None, NOT_NUMERIC)
        When it is not a matrix of numbers.
    (array, problem)
        When it is numeric but not finite, not 2-D or of another shape: "must be a finite
        <rows>x<columns> (or 2-D) matrix, got shape <shape>".

    Examples
    --------
    >>> matrix_problem([[1, 2]], shape=(2, 1))[1]
    'must be a finite 2x1 matrix, got shape (1, 2)'
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        return None, NOT_NUMERIC
    if arr.ndim != 2 or not np.all(np.isfinite(arr)) or (shape and arr.shape != tuple(shape)):
        dims = 'x'.join(map(str, shape)) if shape else '2-D'
        return arr, f'must be a finite {dims} matrix, got shape {arr.shape}'
    return arr, None


def finite_matrix(name: str, value, error: type = ValueError) -> np.ndarray:
    """`value` as a finite 2-D float matrix, else `error` naming the matrix and, for a
    non-finite entry, where it is (row and column from 0): the check of a model's matrices.

    Raises
    ------
    error
        "<name> must be a numeric matrix: <why>", "<name> must be a 2-D matrix, got <k>
        dimension(s)" or "<name> has a non-finite entry at row <i>, column <j>".

    Examples
    --------
    >>> finite_matrix('A', [[1.0, float('nan')]])
    Traceback (most recent call last):
    ...
    ValueError: A has a non-finite entry at row 0, column 1
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise error(f'{name} must be a numeric matrix: {exc}') from None
    if arr.ndim != 2:
        raise error(f'{name} must be a 2-D matrix, got {arr.ndim} dimension(s)')
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise error(f'{name} has a non-finite entry at row {bad[0]}, column {bad[1]}')
    return arr
