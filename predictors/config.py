"""What every model family's configuration dataclass shares: dict round trips and copies."""

from __future__ import annotations

from dataclasses import asdict, fields, replace
from typing import Any, TypeVar

C = TypeVar("C", bound="ConfigDict")


class ConfigDict:
    """Mixin for frozen config dataclasses saved in checkpoints: ``to_dict`` / ``from_dict``
    (unknown keys are an error naming them; absent keys take their defaults, so a file written
    before a field was added still reads) and ``replace``."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls: type[C], d: dict[str, Any]) -> C:
        known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown {cls.__name__} keys {unknown}; known: {sorted(known)}")
        return cls(**d)

    def replace(self: C, **kw) -> C:
        return replace(self, **kw)  # type: ignore[type-var]
