"""MATLAB ``.mat`` files: v4/v5/v7 through SciPy, v7.3 (HDF5) through h5py.

Arrays are returned with MATLAB's own shape and index order (``size(A)`` in MATLAB equals ``a.shape``
here; ``A(i, j, k)`` is ``a[i-1, j-1, k-1]``). v7.3 files store arrays column-major, so HDF5 sees
them transposed; :func:`read_mat` undoes that, and :func:`write_mat` does it when writing v7.3.
"""
from __future__ import annotations

import io
from typing import Dict, Mapping, Sequence

import numpy as np

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.atomic import atomic_path

# MATLAB class names stored in the ``MATLAB_class`` attribute of v7.3 datasets.
_MATLAB_CLASS = {
    np.dtype(np.bool_): "logical", np.dtype(np.float64): "double", np.dtype(np.float32): "single",
    np.dtype(np.uint8): "uint8", np.dtype(np.int8): "int8", np.dtype(np.uint16): "uint16",
    np.dtype(np.int16): "int16", np.dtype(np.uint32): "uint32", np.dtype(np.int32): "int32",
    np.dtype(np.uint64): "uint64", np.dtype(np.int64): "int64",
}


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _is_hdf5(path: PathLike) -> bool:
    """The HDF5 signature at offset 0, 512, 1024, 2048, ... (where the format places its superblock; v7.3
    MAT-files put it at 512, after MATLAB's header). Read here rather than with h5py, whose import costs
    a v5 file's whole read."""
    try:
        with open(path, "rb") as f:
            size = f.seek(0, io.SEEK_END)
            offset = 0
            while offset + len(_HDF5_SIGNATURE) <= size:
                f.seek(offset)
                if f.read(len(_HDF5_SIGNATURE)) == _HDF5_SIGNATURE:
                    return True
                offset = 512 if offset == 0 else 2 * offset
    except OSError:
        return False
    return False


def _read_v73(path: PathLike, fields: Sequence[str]) -> Dict[str, np.ndarray]:
    import h5py
    out = {}
    try:
        with h5py.File(str(path), "r") as f:
            missing = [name for name in fields if name not in f]
            if missing:
                raise FormatError(path, f"MAT-file (v7.3) has no variable(s) {', '.join(missing)}; "
                                        f"found {', '.join(sorted(f.keys())) or 'none'}")
            for name in fields:
                node = f[name]
                if not isinstance(node, h5py.Dataset):
                    raise FormatError(path, f"variable {name!r} is a struct/cell, expected a numeric array")
                data = np.asarray(node[()])
                if node.attrs.get("MATLAB_empty", 0):
                    data = np.zeros((0, 0), dtype=data.dtype)
                mclass = node.attrs.get("MATLAB_class", b"")
                mclass = mclass.decode() if isinstance(mclass, bytes) else str(mclass)
                if data.dtype.kind not in "biuf":
                    raise FormatError(path, f"variable {name!r} has unsupported type {mclass or data.dtype}")
                if mclass == "logical":
                    data = data.astype(bool)
                # Column-major storage: HDF5 dimensions are MATLAB's reversed.
                out[name] = np.ascontiguousarray(data.T)
    except OSError as e:
        raise FormatError(path, f"cannot read MAT-file (v7.3/HDF5): {e}") from None
    return out


def _read_v5(path: PathLike, fields: Sequence[str]) -> Dict[str, np.ndarray]:
    import scipy.io
    try:
        data = scipy.io.loadmat(str(path), variable_names=list(fields), squeeze_me=False)
    except FileNotFoundError:
        raise FormatError(path, "file not found") from None
    except Exception as e:  # SciPy fails on foreign bytes in many ways (IndexError, MatReadError, ...)
        raise FormatError(path, f"not a readable MAT-file: {e or type(e).__name__}") from None
    missing = [name for name in fields if name not in data]
    if missing:
        raise FormatError(path, f"MAT-file has no variable(s) {', '.join(missing)}")
    out = {}
    for name in fields:
        value = np.asarray(data[name])
        if value.dtype.kind not in "biuf":
            raise FormatError(path, f"variable {name!r} is not a numeric array (MATLAB type {value.dtype})")
        out[name] = value
    return out


def read_mat(path: PathLike, fields: Sequence[str]) -> Dict[str, np.ndarray]:
    """Read the numeric variables ``fields`` of a MAT-file of any version.

    Returns:
        ``{name: array}`` with MATLAB's shape (at least 2-D, like MATLAB); logical arrays as ``bool``
        for v7.3 and as ``uint8`` for v5 (SciPy's choice; test them with ``!= 0``).
    Raises:
        FormatError: file missing or unreadable, a variable missing or not a numeric array.
    """
    if _is_hdf5(path):
        return _read_v73(path, fields)
    return _read_v5(path, fields)


_CREATOR = "Created by: dmvsnet"  # no date in the header: the same arrays give the same bytes


def _v5_header() -> bytes:
    """The 128-byte header of a v5 MAT-file."""
    text = f"MATLAB 5.0 MAT-file, Platform: posix, {_CREATOR}".encode()
    return text.ljust(116, b" ") + b"\x00" * 8 + np.uint16(0x0100).tobytes() + b"IM"


def _v73_header() -> bytes:
    """The 512-byte user block MATLAB puts in front of the HDF5 data of a v7.3 MAT-file."""
    text = f"MATLAB 7.3 MAT-file, Platform: GLNXA64, {_CREATOR} HDF5 schema 1.00 .".encode()
    # 116 bytes of text, 8 bytes subsystem offset, version 0x0200, endian indicator 'IM'.
    return text.ljust(116, b" ")[:116] + b" " * 8 + b"\x00\x02" + b"IM" + b"\x00" * (512 - 128)


def write_mat(path: PathLike, arrays: Mapping[str, np.ndarray], version: str = "5") -> None:
    """Write numeric arrays as a MAT-file, atomically: ``version`` ``'5'`` (SciPy) or ``'7.3'`` (HDF5).

    Arrays keep MATLAB's index order: ``arrays['A'][i, j]`` is ``A(i+1, j+1)`` in MATLAB. Scalars and
    vectors are stored as 2-D like MATLAB does.
    """
    if version not in ("5", "7.3"):
        raise ValueError(f"version must be '5' or '7.3', got {version!r}")
    arrays = {name: np.asarray(value) for name, value in arrays.items()}
    with atomic_path(path) as tmp:
        if version == "5":
            import scipy.io
            buf = io.BytesIO()
            buf.write(_v5_header())  # savemat writes no (dated) header of its own past offset 0
            scipy.io.savemat(buf, arrays, do_compression=True, oned_as="column")
            tmp.write_bytes(buf.getvalue())
            return
        import h5py
        with h5py.File(str(tmp), "w", userblock_size=512) as f:
            for name, value in arrays.items():
                if value.ndim < 2:  # MATLAB has no arrays below 2-D
                    value = value.reshape(1, -1) if value.ndim else value.reshape(1, 1)
                if value.dtype not in _MATLAB_CLASS:
                    raise ValueError(f"cannot store dtype {value.dtype} of {name!r} in a MAT-file")
                stored = value.astype(np.uint8) if value.dtype == np.bool_ else value
                ds = f.create_dataset(name, data=np.ascontiguousarray(stored.T), compression="gzip")
                ds.attrs["MATLAB_class"] = np.bytes_(_MATLAB_CLASS[value.dtype])
                if value.dtype == np.bool_:
                    ds.attrs["MATLAB_int_decode"] = np.int32(1)
        with open(tmp, "r+b") as f:
            f.write(_v73_header())


__all__ = ["read_mat", "write_mat"]
