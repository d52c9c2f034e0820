"""The accessors that a bidisperse :class:`~granmix.runs.single.Run` and an N-species
:class:`~granmix.runs.mixture.MixtureRun` share: axes in every unit of the file contract, the
status, the final state, M = 1 - S and the time to maximum mixing in seconds and in t_hat.

A run class mixes :class:`RunView` in and provides ``params``, ``model`` (``grid``,
``seconds_per_t_diff``, ``t_hat_per_t_diff``), ``trajectory`` (``t`` in t_D, ``phi``,
``status``, ``success``), ``S`` and ``tau_m_diff``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..grid import Grid
from ..solvers.base import Array

if TYPE_CHECKING:
    from ..params import Parameters

__all__ = ["RunView"]


class RunView:
    """Shared accessors of a run (see the module docstring for what the run provides)."""

    if TYPE_CHECKING:
        params: Parameters
        model: Any
        trajectory: Any

        @property
        def S(self) -> Array: ...

        @property
        def tau_m_diff(self) -> float: ...

    @property
    def grid(self) -> Grid:
        """The grid of the model."""
        return self.model.grid

    @property
    def status(self) -> str:
        """The solver's status (``"steady"``, ``"t_end"``, ...)."""
        return str(self.trajectory.status)

    @property
    def success(self) -> bool:
        """Whether the solver reached its end without failing."""
        return bool(self.trajectory.success)

    @property
    def steady(self) -> bool:
        """Whether the run stopped at steady state."""
        return bool(self.trajectory.status == "steady")

    @property
    def t_diff(self) -> Array:
        """Sample times in t_D = t D_ref / h^2."""
        return self.trajectory.t

    @property
    def t(self) -> Array:
        """Sample times [s]."""
        return self.trajectory.t * self.model.seconds_per_t_diff

    @property
    def t_hat(self) -> Array:
        """Sample times in t_hat = t f_sl / h."""
        return self.trajectory.t * self.model.t_hat_per_t_diff

    @property
    def z_hat(self) -> Array:
        """Cell centres in z_hat = z / h."""
        return self.grid.centres

    @property
    def z(self) -> Array:
        """Cell centres [m]."""
        return self.grid.centres * self.params.layer_height

    @property
    def phi_final(self) -> Array:
        """The last saved state."""
        return self.trajectory.phi[-1]

    @property
    def M(self) -> Array:
        """Degree of mixing M = 1 - S at the sample times."""
        return 1.0 - self.S

    @property
    def tau_m(self) -> float:
        """Time to maximum mixing [s]."""
        return self.tau_m_diff * self.model.seconds_per_t_diff

    @property
    def tau_m_hat(self) -> float:
        """Time to maximum mixing in t_hat."""
        return self.tau_m_diff * self.model.t_hat_per_t_diff
