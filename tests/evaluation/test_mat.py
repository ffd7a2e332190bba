import numpy as np
import pytest

from dmvsnet.errors import FormatError
from dmvsnet.evaluation.dtu_assets import read_obs_mask
from dmvsnet.evaluation.mat import read_mat, write_mat


@pytest.fixture
def arrays():
    rng = np.random.default_rng(3)
    return {"ObsMask": rng.random((4, 5, 6)) > 0.5, "BB": np.array([[-1.0, 2.0, 3.5], [10.0, 20.0, 30.0]]),
            "Res": np.array([[0.5]])}


def test_v5_and_v73_read_identically(tmp_path, arrays):
    write_mat(tmp_path / "a.mat", arrays, version="5")
    write_mat(tmp_path / "b.mat", arrays, version="7.3")
    a = read_mat(tmp_path / "a.mat", ["ObsMask", "BB", "Res"])
    b = read_mat(tmp_path / "b.mat", ["ObsMask", "BB", "Res"])
    for name in arrays:
        assert a[name].shape == arrays[name].shape == b[name].shape
        np.testing.assert_array_equal(a[name] != 0 if name == "ObsMask" else a[name], arrays[name])
        np.testing.assert_array_equal(b[name], arrays[name])
    # Through the DTU reader both give the same mask, box and resolution.
    for x, y in zip(read_obs_mask(tmp_path / "a.mat"), read_obs_mask(tmp_path / "b.mat")):
        np.testing.assert_array_equal(x, y)


def test_v73_is_column_major_hdf5_with_matlab_header(tmp_path, arrays):
    import h5py
    write_mat(tmp_path / "b.mat", arrays, version="7.3")
    assert (tmp_path / "b.mat").read_bytes()[:10] == b"MATLAB 7.3"
    with h5py.File(tmp_path / "b.mat", "r") as f:
        assert f["ObsMask"].shape == (6, 5, 4)  # MATLAB stores dimensions reversed
        assert f["BB"].attrs["MATLAB_class"] == b"double"
        assert f["ObsMask"].attrs["MATLAB_class"] == b"logical"
        np.testing.assert_array_equal(f["BB"][()], arrays["BB"].T)


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_missing_field_names_the_file(tmp_path, version):
    path = tmp_path / f"ObsMask1_10_{version}.mat"
    write_mat(path, {"ObsMask": np.ones((2, 2, 2), bool), "Res": np.array([[1.0]])}, version=version)
    with pytest.raises(FormatError, match="BB") as e:
        read_obs_mask(path)
    assert str(path) in str(e.value)


def test_garbage_and_missing_files(tmp_path):
    bad = tmp_path / "bad.mat"
    bad.write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(FormatError, match="bad.mat"):
        read_mat(bad, ["P"])
    with pytest.raises(FormatError, match="nothere.mat"):
        read_mat(tmp_path / "nothere.mat", ["P"])


def test_obs_mask_shape_checks(tmp_path):
    path = tmp_path / "m.mat"
    write_mat(path, {"ObsMask": np.ones((2, 2), bool), "BB": np.zeros((2, 3)), "Res": np.array([[1.0]])})
    with pytest.raises(FormatError, match="3-D"):
        read_obs_mask(path)
    write_mat(path, {"ObsMask": np.ones((2, 2, 2), bool), "BB": np.zeros((3, 2)), "Res": np.array([[1.0]])})
    with pytest.raises(FormatError, match="2x3"):
        read_obs_mask(path)


def test_the_format_is_told_by_the_hdf5_signature_as_h5py_tells_it(tmp_path, arrays):
    import h5py

    from dmvsnet.evaluation.mat import _is_hdf5
    write_mat(tmp_path / "a.mat", arrays, version="5")
    write_mat(tmp_path / "b.mat", arrays, version="7.3")
    with h5py.File(tmp_path / "plain.h5", "w") as f:  # superblock at 0
        f["x"] = np.arange(3)
    (tmp_path / "short.mat").write_bytes(b"\x89HDF")
    (tmp_path / "late.mat").write_bytes(b"\0" * 1024 + (tmp_path / "plain.h5").read_bytes())
    for name in ("a.mat", "b.mat", "plain.h5", "short.mat", "late.mat"):
        assert _is_hdf5(tmp_path / name) == h5py.is_hdf5(str(tmp_path / name)), name
    assert [_is_hdf5(tmp_path / n) for n in ("a.mat", "b.mat", "late.mat")] == [False, True, True]
    assert not _is_hdf5(tmp_path / "missing.mat")
