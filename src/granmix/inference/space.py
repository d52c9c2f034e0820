"""The space the fit works in: every fitted parameter mapped to the whole real line.

Positive parameters (A, B, E, p0, u0, d_large, ...) are fitted as ln x, so they stay positive
and a step is a relative change; the size ratio R_d >= 1 as ln(R_d - 1); the fractions in (0, 1)
(``small_fraction``, ``phi_solid``) as logit x. A profile-likelihood interval found in this
space maps back to one in x (monotone maps keep intervals).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import expit, logit

from ..params import ParameterError, Parameters

__all__ = ["Space", "FITTABLE"]

Array = NDArray[np.float64]

#: numeric canonical fields (the text fields ``closure``, ``pressure``, ``shear`` are not fitted)
FITTABLE: tuple[str, ...] = tuple(
    name for name in Parameters.field_names() if name not in ("closure", "pressure", "shear")
)
#: the map of each field that is not a plain ln x
_KIND = {"size_ratio": "log_excess", "small_fraction": "logit", "phi_solid": "logit"}


@dataclass(frozen=True)
class Space:
    """The fitted names and their maps between a value x and its fitting coordinate theta."""

    names: tuple[str, ...]

    @classmethod
    def of(cls, names: Sequence[str] | str) -> Space:
        """Check ``names`` (known, numeric, each once).

        Parameters
        ----------
        names
            The fitted names: a sequence, or one comma-separated string (``"A,B,E"``, as
            ``--fit`` takes them). Surrounding spaces are dropped.

        Raises
        ------
        ParameterError
            No name at all, an empty name (``"B,"``, ``"A,,E"``: its position, counting from 1),
            a name that is not text, an unknown or non-numeric name, or a name given twice.
        """
        try:
            items = names.split(",") if isinstance(names, str) else list(names)
        except TypeError:
            raise ParameterError(
                f"--fit: expected parameter names (e.g. 'A,B,E'), got {names!r}"
            ) from None
        for n in items:
            if not isinstance(n, str):
                raise ParameterError(f"--fit: parameter names must be text, got {n!r}")
        given = ",".join(items)
        names = tuple(n.strip() for n in items)
        if not any(names):
            raise ParameterError("--fit needs at least one parameter name, e.g. --fit A,B,E")
        for i, n in enumerate(names, 1):
            if not n:
                raise ParameterError(
                    f"--fit has an empty name at position {i} in {given!r}: give names separated "
                    "by single commas, e.g. --fit A,B,E"
                )
        for n in names:
            if n not in Parameters.field_names():
                raise ParameterError(
                    f"--fit: unknown parameter {n!r}; accepted names: {', '.join(FITTABLE)}"
                )
            if n not in FITTABLE:
                raise ParameterError(f"--fit: {n!r} names a model choice, not a number to fit")
        if len(set(names)) != len(names):
            raise ParameterError(f"--fit names a parameter twice: {','.join(names)}")
        return cls(names)

    def __len__(self) -> int:
        return len(self.names)

    def kind(self, name: str) -> str:
        """``"log"``, ``"log_excess"`` (ln(x - 1)) or ``"logit"``."""
        return _KIND.get(name, "log")

    def to_theta(self, x: Array) -> Array:
        """Values (last axis: the names) to fitting coordinates."""
        x = np.asarray(x, dtype=float)
        out = np.empty_like(x)
        for j, n in enumerate(self.names):
            out[..., j] = self._fwd(self.kind(n), x[..., j])
        return out

    def to_x(self, theta: Array) -> Array:
        """Fitting coordinates (last axis: the names) to values."""
        theta = np.asarray(theta, dtype=float)
        out = np.empty_like(theta)
        for j, n in enumerate(self.names):
            out[..., j] = self._inv(self.kind(n), theta[..., j])
        return out

    def derivative(self, theta: Array) -> Array:
        """dx/dtheta of each name (to carry standard errors from theta to x)."""
        theta = np.asarray(theta, dtype=float)
        x = self.to_x(theta)
        out = np.empty_like(theta)
        for j, n in enumerate(self.names):
            k = self.kind(n)
            out[..., j] = (
                x[..., j]
                if k == "log"
                else x[..., j] - 1.0
                if k == "log_excess"
                else x[..., j] * (1.0 - x[..., j])
            )
        return out

    def x_of(self, name: str, theta: float) -> float:
        """The value of ``name`` at fitting coordinate ``theta`` (+-inf: the range's ends)."""
        return float(self._inv(self.kind(name), np.asarray(theta, dtype=float)))

    @staticmethod
    def _fwd(kind: str, x: Array) -> Array:
        with np.errstate(divide="ignore", invalid="ignore"):
            if kind == "log":
                return np.log(x)
            if kind == "log_excess":
                return np.log(x - 1.0)
            return logit(x)

    @staticmethod
    def _inv(kind: str, theta: Array) -> Array:
        with np.errstate(over="ignore"):
            if kind == "log":
                return np.exp(theta)
            if kind == "log_excess":
                return 1.0 + np.exp(theta)
            return expit(theta)

    def check_start(self, params: Parameters) -> Array:
        """theta of the starting values; refuses a start on the edge (E = 0, R_d = 1)."""
        x = np.array([getattr(params, n) for n in self.names], dtype=float)
        theta = self.to_theta(x)
        for n, v, th in zip(self.names, x, theta, strict=True):
            if not np.isfinite(th):
                edge = {"log": "> 0", "log_excess": "> 1", "logit": "in (0, 1)"}[self.kind(n)]
                raise ParameterError(
                    f"--fit {n}: the starting value {n}={v:g} is on the edge of its range; start "
                    f"from a value {edge} (--start {n}=VALUE)"
                )
        return theta
