"""The files of a scene ``dmvsnet sfm`` and ``dmvsnet import-colmap`` write (see
:mod:`~dmvsnet.sfm.colmap_import` and :mod:`~dmvsnet.sfm.mapping`), so that ``--overwrite`` replaces a
scene folder of theirs, also one an earlier version wrote, and nothing else
(:mod:`~dmvsnet.pipeline.whole_out`)."""
from __future__ import annotations

from dmvsnet.pipeline.whole_out import FolderLayout

SCENE_FILES = (
    r"images/\d{8,}\.jpg",
    r"cams/\d{8,}_cam\.txt",
    r"pair\.txt",
    r"image_names\.json",
    r"image_names\.txt",  # earlier versions' names file
    # the COLMAP model sfm keeps (pycolmap 3.12 and later add rigs and frames)
    r"sparse/(cameras|images|points3D|rigs|frames)\.bin",
)
# every complete scene has it (write_scene writes it; the scene is put in place only when complete)
SCENE_MARKERS = (r"pair\.txt",)

SFM_SCENE = FolderLayout("sfm", SCENE_FILES, SCENE_MARKERS, kin=("import-colmap",))
IMPORTED_SCENE = FolderLayout("import-colmap", SCENE_FILES, SCENE_MARKERS, kin=("sfm",))

__all__ = ["SCENE_FILES", "SCENE_MARKERS", "SFM_SCENE", "IMPORTED_SCENE"]
