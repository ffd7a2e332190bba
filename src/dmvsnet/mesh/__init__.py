"""Surface meshes from fused point clouds: screened Poisson reconstruction, trimmed where no point
supports it, coloured from the points, written as PLY or binary glTF."""
from dmvsnet.mesh.options import MeshOptions
from dmvsnet.mesh.surface import Mesh, mesh_cloud, mesh_file

__all__ = ["MeshOptions", "Mesh", "mesh_cloud", "mesh_file"]
