"""A fusion input with more views than a small view cache holds: the parity fixture's four views
copied three times (views 4g + i are copies of view i), each reference's sources taken from the
other copies, so fusing it evicts views and reads them again."""
import shutil
from pathlib import Path

import pytest

from dmvsnet.io import ViewPair, read_pair, write_pair

COPIES = 3
FILES = {"depth_est": "{:08d}.pfm", "confidence": "{:08d}.pfm", "cams": "{:08d}_cam.txt",
         "images": "{:08d}.jpg"}


@pytest.fixture
def replicated_scene(parity_dir, tmp_path):
    """-> (pair file, prediction folder) of 12 views; reference 4g + i has the sources of view i
    from copies g + 1, g + 2, ... (a 4-view window each)."""
    src, scene = parity_dir / "fusion/input", tmp_path / "scene"
    for folder, pattern in FILES.items():
        (scene / folder).mkdir(parents=True)
        for g in range(COPIES):
            for i in range(4):
                shutil.copy(src / folder / pattern.format(i), scene / folder / pattern.format(4 * g + i))
    pairs = []
    for g in range(COPIES):
        for p in read_pair(parity_dir / "data/scan1/pair.txt"):
            srcs = [4 * ((g + k + 1) % COPIES) + s for k, s in enumerate(p.srcs)]
            pairs.append(ViewPair(4 * g + p.ref, srcs, p.scores))
    write_pair(tmp_path / "pair.txt", pairs)
    return Path(tmp_path / "pair.txt"), scene
