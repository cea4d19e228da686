"""VTK XML UnstructuredGrid (.vtu) frames of vertex cells, base64 binary inline, and the
ParaView collection (.pvd) that lists them with their times."""

from __future__ import annotations

import base64
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .atomic import write_text

_VTK_TYPES = {np.dtype("float64"): "Float64", np.dtype("float32"): "Float32", np.dtype("int64"): "Int64",
              np.dtype("int32"): "Int32", np.dtype("int8"): "Int8", np.dtype("uint8"): "UInt8"}


def _encode(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    raw = a.tobytes()
    return base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")


def _data_array(name: str, a: np.ndarray) -> str:
    ncomp = 1 if a.ndim == 1 else a.shape[1]
    return (f'<DataArray type="{_VTK_TYPES[a.dtype]}" Name={quoteattr(name)} NumberOfComponents="{ncomp}" '
            f'format="binary">{_encode(a)}</DataArray>')


def vtu_text(points: np.ndarray, point_data: dict[str, np.ndarray]) -> str:
    n = points.shape[0]
    arrays = "".join(_data_array(k, np.asarray(v)) for k, v in point_data.items())
    return (
        '<?xml version="1.0"?>\n'
        '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">\n'
        f'<UnstructuredGrid><Piece NumberOfPoints="{n}" NumberOfCells="{n}">\n'
        f'<PointData>{arrays}</PointData>\n'
        f'<Points>{_data_array("Points", np.asarray(points, np.float64))}</Points>\n'
        '<Cells>'
        f'{_data_array("connectivity", np.arange(n, dtype=np.int64))}'
        f'{_data_array("offsets", np.arange(1, n + 1, dtype=np.int64))}'
        f'{_data_array("types", np.ones(n, dtype=np.uint8))}'
        '</Cells>\n</Piece></UnstructuredGrid>\n</VTKFile>\n'
    )


def write_vtu(path: Path, points: np.ndarray, point_data: dict[str, np.ndarray]) -> int:
    """A VTU file of the points and their arrays; returns its size [bytes]."""
    return write_text(path, vtu_text(points, point_data))


def write_pvd(path: Path, entries: list[tuple[float, str]]) -> int:
    """entries: (time [s], file path relative to the .pvd); returns the file's size [bytes]."""
    rows = "\n".join(f'  <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(f)}/>' for t, f in entries)
    return write_text(path, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                     f'<Collection>\n{rows}\n</Collection>\n</VTKFile>\n')


def read_pvd(path: Path) -> list[tuple[float, str]]:
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]
