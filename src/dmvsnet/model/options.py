"""Network settings with the presets the released models were run with."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from dmvsnet.model.variants import VARIANT_SPECS, VariantSpec
from dmvsnet.options import Options

VARIANTS = tuple(VARIANT_SPECS)
SELECTIONS = ("checkerboard", "min")


@dataclass(frozen=True)
class ModelOptions(Options):
    """Architecture and depth-sampling settings.

    ndepths: hypotheses per stage; interval_ratios: stage step in units of the plane-sweep interval;
    num_depth / interval_scale: plane-sweep planes and the factor applied to the cam file's interval;
    inverse_depth: sample uniformly in inverse depth; refine_temperature: logit scale (alpha) of the
    cascade dual-depth softmax; selection: how the final depth is taken from the dual depths.
    """

    PREFIX = "model"

    ndepths: Tuple[int, ...] = (48, 32, 8)
    interval_ratios: Tuple[float, ...] = (4.0, 2.0, 1.0)
    num_depth: int = 192
    interval_scale: float = 1.06
    inverse_depth: bool = True
    base_channels: int = 8
    groups: int = 2
    refine_temperature: float = 5.0
    variant: str = "full"
    selection: str = "checkerboard"

    def check(self) -> "ModelOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        if len(self.ndepths) != 3 or len(self.interval_ratios) != 3:
            self.fail("the cascade has 3 stages: give 3 ndepths and 3 interval_ratios")
        if any(n % 8 for n in self.ndepths):
            self.fail(f"each stage's hypothesis count (ndepths) must be a multiple of 8, got {self.ndepths}")
        self.require_one_of("variant", VARIANTS)
        self.require_one_of("selection", SELECTIONS)
        return self

    @property
    def spec(self) -> VariantSpec:
        """What the variant's network and loss contain."""
        return VARIANT_SPECS[self.variant]

    @classmethod
    def dtu(cls) -> "ModelOptions":
        """The release's DTU test settings."""
        return cls()

    @classmethod
    def tanks(cls) -> "ModelOptions":
        """The release's Tanks and Temples test settings (no inverse depth)."""
        return cls(ndepths=(64, 32, 8), interval_ratios=(3.0, 2.0, 1.0), inverse_depth=False)

    @classmethod
    def blendedmvs(cls) -> "ModelOptions":
        """The release's BlendedMVS fine-tuning settings."""
        return cls(num_depth=128, inverse_depth=False)

    @classmethod
    def synthetic(cls) -> "ModelOptions":
        return cls()


PRESETS = {"dtu": ModelOptions.dtu, "tanks": ModelOptions.tanks, "blendedmvs": ModelOptions.blendedmvs,
           "synthetic": ModelOptions.synthetic}

__all__ = ["ModelOptions", "PRESETS", "VARIANTS", "SELECTIONS"]
