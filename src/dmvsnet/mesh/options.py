"""Settings of ``dmvsnet mesh``: screened Poisson reconstruction, trimming, decimation."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from dmvsnet.options import Options


@dataclass(frozen=True)
class MeshOptions(Options):
    """``depth``: octree depth of the Poisson solve (a grid of at most 2^depth cells along the
    bounding box); None: chosen from the cloud (:func:`~dmvsnet.mesh.depth_choice.choose_depth`: the
    finest depth, at most ``max_depth``, whose occupied cells hold ``cell_points`` points each on
    average), as ``reconstruct`` and ``demo`` mesh; ``max_depth``, ``cell_points``: that choice's cap
    and target; ``point_weight``: the screening, how strongly the surface is held to the points
    (0: plain Poisson); ``trim_cells``: faces with a vertex farther than this many octree cells from
    every point are removed (0: off); ``density_quantile``: vertices whose Poisson density (points
    behind them) is below this quantile are removed too (0: off); ``faces``: decimate to at most this
    many faces (None: as reconstructed); ``normal_neighbours``: points per normal when the cloud has
    none; ``threads``: 0 for all cores.

    Defaults measured on the demo's scene (docs/mesh.md, DTU overall of the mesh at depth 9, and the
    times there): depth 10 takes 3x as long as 9 for 0.04 mm; screening
    100 gave 1.573 mm where Open3D's default 2 gave 1.70 and 10 gave 1.67 (a mesh held to the points
    keeps what the smoothing rounds off); trimming at 4 cells was best (1.5 cells: 1.599 mm, 3: 1.586,
    6: 1.577, 10: 1.596), keeping small filled holes and dropping the extrapolated sheets; a density
    quantile only cost completeness there.
    """

    PREFIX = "mesh"

    depth: Optional[int] = 9
    max_depth: int = 9
    cell_points: float = 1.2
    point_weight: float = 100.0
    trim_cells: float = 4.0
    density_quantile: float = 0.0
    faces: Optional[int] = None
    normal_neighbours: int = 30
    threads: int = 0

    def check(self) -> "MeshOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting; return self."""
        # at most 2^13 cells a side: past that the solver's memory outgrows a workstation
        for name in ("depth", "max_depth"):
            self.require_int(name, at_least=4, optional=name == "depth")
            value = getattr(self, name)
            if value is not None and value > 13:
                self.fail(f"{name} must be at most 13, got {value}")
        self.require_positive("cell_points")
        self.require_non_negative("point_weight", "trim_cells")
        self.require_in_range("density_quantile", 0.0, 0.99)
        self.require_int("faces", at_least=4, optional=True, why=" (a tetrahedron)")
        self.require_int("normal_neighbours", at_least=3, why=" (a plane needs three points)")
        self.require_int("threads", at_least=0)
        return self

    @classmethod
    def from_points(cls, max_depth: int = 9, **changes) -> "MeshOptions":
        """The depth chosen from the cloud, at most ``max_depth`` (``reconstruct``'s and ``demo``'s mesh)."""
        return cls(depth=None, max_depth=max_depth, **changes)


__all__ = ["MeshOptions"]
