"""Turtlebot navigation worlds (placeholder until issue 3 lands)."""


def register_envs() -> None:
    """Register the gymnasium ids (filled in by the environment module)."""
