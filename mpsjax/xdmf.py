"""XDMF 3 sidecar for an mpsjax HDF5 run file, so ParaView (or VisIt) opens a run directly.

The sidecar holds no particle data: it is a small XML file that points into the run's
HDF5 file (layout in :mod:`mpsjax.io` and the README, "HDF5 layout"):

* a temporal collection (``GridType="Collection" CollectionType="Temporal"``) with one
  ``Uniform`` grid per frame, its ``Time`` from ``frames/time``;
* each grid: ``Polyvertex`` topology (one vertex per particle), ``XY`` geometry from
  ``frames/position[f]`` (ParaView sets z = 0), and point attributes

  - ``pressure`` (Scalar, Pa) from ``frames/pressure[f]``,
  - ``velocity`` (Vector, m/s, 2 components: see below) from ``frames/velocity[f]``,
  - ``kind`` (Scalar, int: the codes of the root attribute ``kinds``) from ``frames/kind``.

One frame of a (F, N, ...) dataset is selected with a ``HyperSlab`` DataItem (start,
stride, count per dimension; XDMF model, "HyperSlab").

**Velocity**: a 2-component ``Vector`` attribute (``Dimensions="N 2"``), as meshio
writes it. Checked with VTK 9.7's ``vtkXdmfReader`` (ParaView's "XDMF Reader"): it
pads the array to 3 components (v_z = 0) and makes it the active point vectors, so
glyphs and stream tracers use it directly; the geometry comes back as (x, y, 0) and
the Polyvertex topology as one vertex cell per particle. ParaView's "Xdmf3 Reader"
accepts a vector as such only with 3 components (``vtkXdmf3DataSet``), so there the
velocity is a 2-component array (the pip VTK wheel has no Xdmf3 reader: not checked).
A ``Function`` DataItem was considered to pad it in the XML and rejected: ``JOIN``
interleaves in XDMF 2 but concatenates in XDMF 3 (``XdmfFunction::join``), and the
XDMF 3 interlace operator ``#`` is not read by the XDMF 2 reader (measured: 0 tuples).

Run it as ``python -m mpsjax.xdmf RUN.h5 [-o RUN.xdmf]``.
"""

from __future__ import annotations

import argparse
import os
import xml.etree.ElementTree as ET

import h5py
import numpy as np

__all__ = ["write_xdmf"]

FRAME_DATASETS = ("frames/time", "frames/position", "frames/velocity", "frames/pressure", "frames/kind")


def _number_type(dtype: np.dtype) -> tuple[str, str]:
    """XDMF ``NumberType`` and ``Precision`` (bytes) of a numpy dtype."""
    dtype = np.dtype(dtype)
    if dtype.kind == "f":
        return "Float", str(dtype.itemsize)
    if dtype.kind == "i":
        return "Int", str(dtype.itemsize)
    if dtype.kind == "u":
        return "UInt", str(dtype.itemsize)
    raise ValueError(f"no XDMF number type for dtype {dtype}")


def _dims(shape) -> str:
    return " ".join(str(int(s)) for s in shape)


def _heavy(parent: ET.Element, h5_ref: str, path: str, shape, dtype) -> ET.Element:
    """A DataItem that reads a whole HDF5 dataset ``h5_ref:/path``."""
    number, precision = _number_type(dtype)
    item = ET.SubElement(parent, "DataItem", Dimensions=_dims(shape), NumberType=number,
                         Precision=precision, Format="HDF")
    item.text = f"{h5_ref}:/{path}"
    return item


def _slab(parent: ET.Element, h5_ref: str, path: str, shape, dtype, start, count) -> ET.Element:
    """A HyperSlab DataItem: ``path[start : start + count]`` (stride 1), squeezed to the
    dimensions of ``count`` with the leading ones dropped."""
    out_shape = [c for c in count]
    while len(out_shape) > 1 and out_shape[0] == 1:
        out_shape = out_shape[1:]
    if len(out_shape) > 1 and out_shape[-1] == 1:
        out_shape = out_shape[:-1]
    slab = ET.SubElement(parent, "DataItem", ItemType="HyperSlab", Dimensions=_dims(out_shape),
                         Type="HyperSlab")
    sel = ET.SubElement(slab, "DataItem", Dimensions=f"3 {len(shape)}", NumberType="UInt",
                        Precision="4", Format="XML")
    sel.text = " ".join(map(str, start)) + "  " + " ".join(["1"] * len(shape)) + "  " + " ".join(map(str, count))
    _heavy(slab, h5_ref, path, shape, dtype)
    return slab


def write_xdmf(h5_path: str, xdmf_path: str | None = None) -> str:
    """Write an XDMF 3 sidecar for the run file ``h5_path``; return its path.

    Args:
        h5_path: an mpsjax HDF5 run file (``frames/*`` datasets, see :mod:`mpsjax.io`).
        xdmf_path: where to write (default: ``h5_path`` with the extension ``.xdmf``).
            The HDF5 file is referenced relative to the sidecar's folder when both
            are in the same folder tree, so the pair can be moved together.

    Raises:
        mpsjax.io.RunFileError: ``h5_path`` is not a run file.
        KeyError: a ``frames/*`` dataset is missing.
        ValueError: the datasets' shapes disagree.
    """
    from .io import check_run_file

    check_run_file(h5_path)
    if xdmf_path is None:
        xdmf_path = os.path.splitext(h5_path)[0] + ".xdmf"
    rel = os.path.relpath(os.path.abspath(h5_path), os.path.dirname(os.path.abspath(xdmf_path)))
    h5_ref = rel if not rel.startswith("..") else os.path.abspath(h5_path)

    with h5py.File(h5_path, "r") as f:
        missing = [p for p in FRAME_DATASETS if p not in f]
        if missing:
            raise KeyError(f"{h5_path} has no {', '.join(missing)}: not an mpsjax run file")
        times = f["frames/time"][()]
        pos, vel, prs, kind = (f[p] for p in FRAME_DATASETS[1:])
        n_frames, n = len(times), kind.shape[0]
        # a run that failed mid-chunk may have one dataset one frame longer than another
        n_frames = min(n_frames, pos.shape[0], vel.shape[0], prs.shape[0])
        if pos.shape[1:] != (n, 2) or vel.shape[1:] != (n, 2) or prs.shape[1:] != (n,):
            raise ValueError(f"{h5_path}: frames/position {pos.shape}, velocity {vel.shape}, "
                             f"pressure {prs.shape} do not match frames/kind ({n},)")
        shapes = {p: f[p].shape for p in FRAME_DATASETS}
        dtypes = {p: f[p].dtype for p in FRAME_DATASETS}
        scene = str(f.attrs.get("scene", "run"))

    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    series = ET.SubElement(domain, "Grid", Name=scene, GridType="Collection", CollectionType="Temporal")
    P, V, p_, K = "frames/position", "frames/velocity", "frames/pressure", "frames/kind"
    for i in range(n_frames):
        grid = ET.SubElement(series, "Grid", Name=f"frame_{i:05d}", GridType="Uniform")
        ET.SubElement(grid, "Time", Value=repr(float(times[i])))
        ET.SubElement(grid, "Topology", TopologyType="Polyvertex", NumberOfElements=str(n),
                      NodesPerElement="1")
        geometry = ET.SubElement(grid, "Geometry", GeometryType="XY")
        _slab(geometry, h5_ref, P, shapes[P], dtypes[P], (i, 0, 0), (1, n, 2))
        attr = ET.SubElement(grid, "Attribute", Name="pressure", AttributeType="Scalar", Center="Node")
        _slab(attr, h5_ref, p_, shapes[p_], dtypes[p_], (i, 0), (1, n))
        attr = ET.SubElement(grid, "Attribute", Name="velocity", AttributeType="Vector", Center="Node")
        _slab(attr, h5_ref, V, shapes[V], dtypes[V], (i, 0, 0), (1, n, 2))
        attr = ET.SubElement(grid, "Attribute", Name="kind", AttributeType="Scalar", Center="Node")
        _heavy(attr, h5_ref, K, shapes[K], dtypes[K])

    ET.indent(root, space=" ")
    with open(xdmf_path, "wb") as out:
        out.write(b'<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n')
        out.write(ET.tostring(root))
        out.write(b"\n")
    return xdmf_path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpsjax.xdmf",
                                 description="Write an XDMF 3 sidecar for an mpsjax HDF5 run file "
                                             "(open the .xdmf in ParaView with its 'XDMF Reader').")
    ap.add_argument("file", help="HDF5 run file")
    ap.add_argument("-o", "--out", default=None, help="XDMF file (default: FILE with .xdmf)")
    args = ap.parse_args(argv)
    print(write_xdmf(args.file, args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
