"""Grading: compare a student's function with the library's reference on test inputs and
say in plain words how the answer differs."""
from __future__ import annotations

import warnings

import numpy as np


class CheckFailed(AssertionError):
    """A student's answer differs from the reference; the message says how."""

    def _render_traceback_(self) -> list[str]:
        """What IPython and Jupyter show instead of a traceback: the message alone, not twenty
        lines of grading code."""
        return [f"\x1b[31mCheckFailed\x1b[0m: {self}"]


def describe_difference(got, want, atol: float = 1e-6, rtol: float = 1e-5) -> str | None:
    """None when `got` matches `want` (numbers or arrays), else a sentence saying how it differs."""
    got, want = (v.detach().cpu().numpy() if hasattr(v, "detach") else v for v in (got, want))
    try:
        got_array = np.asarray(got, dtype=np.float64)
    except (TypeError, ValueError):
        return f"you returned a {type(got).__name__}, expected numbers like {np.asarray(want).dtype}"
    want_array = np.asarray(want, dtype=np.float64)
    if got_array.shape != want_array.shape:
        return f"it has shape {got_array.shape}, expected {want_array.shape}"
    if not np.all(np.isfinite(got_array)):
        return "it contains NaN or inf"
    wrong = ~np.isclose(got_array, want_array, atol=atol, rtol=rtol)
    if not wrong.any():
        return None
    if got_array.ndim == 0:
        return f"you gave {got_array.item():.6g}, expected {want_array.item():.6g}"
    first = tuple(int(i) for i in np.argwhere(wrong)[0])
    message = (f"{wrong.sum()} of {wrong.size} entries differ; the first at index {first}: "
               f"you gave {got_array[first]:.6g}, expected {want_array[first]:.6g}")
    if want_array.size <= SMALL:
        message += f" (all of yours: {_values(got_array)}, expected {_values(want_array)})"
    return message


def check_against_reference(student, reference, cases, name: str, hint: str = "",
                            difference=describe_difference) -> None:
    """Call `student` and `reference` on each case (a tuple of arguments) and raise CheckFailed
    at the first case where `difference(got, want)` reports a difference; print "Correct: ..."
    with the number of cases when none does. The student's warnings are printed once each, not
    sent to stderr: nbgrader's autograder gives no points to a test cell that writes to stderr."""
    n, warned = 0, set()
    for args in cases:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            got = student(*args)
        for message in (f"{w.category.__name__}: {w.message}" for w in caught):
            if message not in warned:
                print(f"Your function warned: {message}")
                warned.add(message)
        want = reference(*args)
        problem = difference(got, want)
        if problem is not None:
            shown = ", ".join(_short(a) for a in args)
            raise CheckFailed(f"{name}({shown}) is not right: {problem}." + (f" Hint: {hint}" if hint else ""))
        n += 1
    print(f"Correct: {name} agrees with the reference on {n} test inputs.")


SMALL = 6   # arrays up to this many entries are shown with their values


def _values(array: np.ndarray) -> str:
    return str(np.round(np.asarray(array, dtype=np.float64), 4).tolist())


def _short(value) -> str:
    """A short description of an argument for messages: the shape, and the values if few."""
    if hasattr(value, "shape") and hasattr(value, "dtype"):
        array = value.detach().cpu().numpy() if hasattr(value, "detach") else np.asarray(value)
        kind = f"{type(value).__name__} of shape {tuple(array.shape)}"
        return f"<{kind}: {_values(array)}>" if array.size <= SMALL else f"<{kind}>"
    if hasattr(value, "n_traj"):
        return f"<{value.n_traj} trajectories of {value.horizon} steps>"
    text = repr(value.tolist() if hasattr(value, "tolist") else value)
    return text if len(text) < 40 else f"<{type(value).__name__}>"
