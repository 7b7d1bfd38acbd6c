"""Domain exceptions.

Bad input raises :class:`InputError` (a ``ValueError``) with a message that names the
parameter or file, what was received and how to fix it. Physics failures have their own
types so a study can catch them and record the case instead of crashing.
"""


class ArticularError(Exception):
    """Base class of every error raised on purpose by articular."""


class InputError(ArticularError, ValueError):
    """Input that cannot be used as given (shape, value, file content)."""


class MissingDependencyError(ArticularError, ImportError):
    """An optional dependency a command needs is not installed; the message names the extra."""


class UnitsError(InputError):
    """Geometry whose size disagrees with the declared length unit."""


class NoContactError(ArticularError):
    """The two surfaces do not touch where contact was required."""


class EquilibriumError(ArticularError):
    """A force-controlled solve found no pose that balances the load.

    Attributes
    ----------
    iterations : int
        Newton iterations performed before giving up.
    residual_N : float
        Norm of the unbalanced generalised force at the last iterate (N, N·mm mixed).
    """

    def __init__(self, message: str, *, iterations: int = 0, residual_N: float = float("nan")):
        super().__init__(message)
        self.iterations = iterations
        self.residual_N = residual_N
