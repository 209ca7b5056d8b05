"""The paper's multiplicative epsilon schedule."""

from __future__ import annotations


def epsilon_at(iteration: int, *, start: float, minimum: float, factor: float, every: int) -> float:
    """Epsilon after ``iteration`` training iterations.

    Every ``every`` iterations epsilon is multiplied by ``factor`` and floored at ``minimum``
    (released implementation: ``eps <- max(min, factor * eps)``), which is
    ``max(minimum, start * factor ** (iteration // every))``.
    """
    if every < 1:
        raise ValueError(f"expected every >= 1; got {every}")
    return max(minimum, start * factor ** (iteration // every))
