"""Errors that carry the offending input so the CLI can print one line: ``error: <path>: <reason>``."""
from __future__ import annotations


class InputError(Exception):
    """A user-supplied input (mesh, annotation, config, model reference) is unusable."""

    def __init__(self, source: object, reason: str) -> None:
        self.source = str(source)
        self.reason = reason
        super().__init__(f"{self.source}: {reason}")

    def __reduce__(self):          # pickled whole (a grasp trial's error from its worker process)
        return type(self), (self.source, self.reason)


class ModelNotFoundError(InputError):
    """No trained model is available under the requested reference."""
