"""What every component without state does for its slave's state calls."""

from __future__ import annotations


class Stateless:
    """A component whose outputs are a function of its inputs alone (a bearing's force law):
    a step has nothing to undo and an FMU state nothing to hold."""

    def undo(self) -> None:
        pass

    def get_state(self) -> dict:
        return {}

    def set_state(self, state: dict) -> None:
        pass
