"""Public error classes of the atlas (import them from ``atlas``).

Bad *input* is always a ``ValueError`` naming the argument and its valid range (configuration keys,
speeds, tau, D, masks, files: ``atlas.cubes.io.CubeError`` is a ``ValueError`` too). The classes
here are for valid input on which the numerics cannot deliver their contract:

- ``SolverError``: the steady-state solver cannot produce a solution at this input (e.g. a
  speed exactly on a double root of the dispersion relation that no nearby speed resolves);
- ``AccuracyError``: a solution exists but cannot meet the stated accuracy (the soft version is
  ``atlas.AccuracyWarning``, which carries the error estimate).

Both derive from ``ArithmeticError`` (a numerical failure, not a bug of the caller), never from
a private class, so ``except atlas.SolverError`` catches every solver failure.
"""

from __future__ import annotations

__all__ = ["AccuracyError", "CriterionFailure", "SolverError"]


class SolverError(ArithmeticError):
    """The steady-state solver could not produce a solution for this (valid) input."""


class AccuracyError(SolverError):
    """A solution exists but cannot meet the accuracy contract (|w error| < 1e-6)."""


class CriterionFailure(RuntimeError):
    """A criterion's own code raised while it was evaluated (a plug-in's bug, typically).

    The message names the criterion, where it comes from (its file, for plug-ins), the speed,
    the exception and the innermost frame that raised it; ``trace`` keeps the full traceback
    text of the process that ran it (``atlas --traceback`` prints it). Picklable, so that it
    crosses from a worker process intact.
    """

    def __init__(self, message: str, trace: str = "") -> None:
        super().__init__(message)
        self.trace = trace

    def __reduce__(self):
        return (type(self), (str(self), self.trace))

    @classmethod
    def wrap(cls, exc: BaseException, criterion: str, source: str | None, v: float):
        """The failure of ``exc``, raised by criterion ``criterion`` (from the file or module
        ``source``, None for the package's own) at speed v. "Where" is the innermost frame in
        the criterion's own file (code shipped to a worker by cloudpickle is named
        ``<dynamic-code>`` there: that is the plug-in's file too), else the innermost frame."""
        import traceback

        frames = traceback.extract_tb(exc.__traceback__)
        own = [f for f in frames if f.filename in (source, "<dynamic-code>")]
        where = ""
        if frames:
            f = (own or frames)[-1]
            path = source if f.filename == "<dynamic-code>" and source else f.filename
            where = f" in {f.name} ({_short(path)}:{f.lineno})"
        origin = f" ({_short(source)})" if source else ""
        text = " ".join(f"{type(exc).__name__}: {exc}".split())
        trace = "".join(traceback.format_exception(exc))
        return cls(f"criterion {criterion!r}{origin} raised {text}{where}, at v = {v:g}", trace)


def _short(path: str) -> str:
    """A path relative to the working directory when it is inside it."""
    import os

    if path.startswith(("<", "module ")):
        return path
    rel = os.path.relpath(path)
    return path if rel.startswith("..") else rel
