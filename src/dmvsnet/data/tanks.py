"""Tanks and Temples test settings of the released model: per-scene maximum image size and the
confidence thresholds (stage 1, stage 2, final) used by its dynamic fusion."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional, Tuple


@dataclass(frozen=True)
class TanksScene:
    max_h: int
    max_w: int
    conf: Tuple[float, float, float]


_FULL = (1080, 2048)
TANKS_SCENES: Dict[str, TanksScene] = {
    # intermediate
    "Family": TanksScene(*_FULL, (0.6, 0.7, 0.95)),
    "Francis": TanksScene(*_FULL, (0.6, 0.7, 0.95)),
    "Horse": TanksScene(*_FULL, (0.15, 0.4, 0.8)),
    "Lighthouse": TanksScene(*_FULL, (0.6, 0.7, 0.95)),
    "M60": TanksScene(*_FULL, (0.35, 0.65, 0.85)),
    "Panther": TanksScene(896, 1216, (0.1, 0.15, 0.9)),
    "Playground": TanksScene(*_FULL, (0.6, 0.75, 0.95)),
    "Train": TanksScene(*_FULL, (0.3, 0.6, 0.95)),
    # advanced
    "Auditorium": TanksScene(*_FULL, (0.0, 0.0, 0.4)),
    "Ballroom": TanksScene(*_FULL, (0.0, 0.0, 0.5)),
    "Courtroom": TanksScene(*_FULL, (0.0, 0.0, 0.4)),
    "Museum": TanksScene(*_FULL, (0.0, 0.0, 0.7)),
    "Palace": TanksScene(*_FULL, (0.0, 0.0, 0.7)),
    "Temple": TanksScene(*_FULL, (0.0, 0.0, 0.4)),
}


def tanks_scene(name: str) -> Optional[TanksScene]:
    """Settings of a Tanks and Temples scene by folder name, or None for other scenes."""
    return TANKS_SCENES.get(name)


__all__ = ["TanksScene", "TANKS_SCENES", "tanks_scene"]
