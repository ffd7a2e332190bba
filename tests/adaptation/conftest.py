import pytest

from dmvsnet.data.mvs_folder import MVSFolderScene
from dmvsnet.model.checkpoint import load_network


@pytest.fixture(scope="module")
def scene_and_model(parity_dir):
    """The parity fixture's scan1 shrunk to 64x64, 2 views: its first 3 samples and the network."""
    model, _ = load_network(parity_dir / "checkpoint.ckpt")
    mo = model.options
    scene = MVSFolderScene(parity_dir / "data/scan1", 2, 64, 64, mo.num_depth, mo.interval_scale,
                           mo.inverse_depth)
    return [scene.load(p) for p in scene.pairs[:3]], model.eval()
