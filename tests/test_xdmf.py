"""XDMF sidecar: valid XML that names HDF5 datasets which exist, with the declared shapes."""

import os
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from mpsjax import Config, scenes, simulate
from mpsjax.io import RunFileError
from mpsjax.xdmf import write_xdmf


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("xdmf") / "hydro.h5")
    simulate(scenes.hydrostatic(dx=0.04), Config(dt=2e-3, t_end=0.02, output_every=0.01), out=path,
             progress=False)
    return path


def _dims(item):
    return tuple(int(d) for d in item.get("Dimensions").split())


def _heavy(item, folder):
    """(file, dataset path) of a Format="HDF" DataItem, resolved against the sidecar's folder."""
    ref = item.text.strip()
    file, path = ref.rsplit(":", 1)
    return os.path.join(folder, file), path


def _selected_shape(slab, h5):
    """Check one HyperSlab against the dataset it cuts; return the shape it selects."""
    sel, src = list(slab.findall("DataItem"))
    rank = len(_dims(src))
    assert _dims(sel) == (3, rank)
    start, stride, count = np.array(sel.text.split(), int).reshape(3, rank)
    assert h5[_heavy(src, "")[1]].shape == _dims(src)
    shape = np.asarray(_dims(src))
    assert np.all(start >= 0) and np.all(stride >= 1)
    assert np.all(start + stride * (count - 1) < shape), "selection reaches past the dataset"
    return tuple(int(c) for c in count)


def test_sidecar_names_existing_datasets_with_their_shapes(run_file, tmp_path):
    xdmf = write_xdmf(run_file, str(tmp_path / "side.xdmf"))
    folder = os.path.dirname(xdmf)
    root = ET.parse(xdmf).getroot()  # raises on invalid XML
    assert root.tag == "Xdmf" and root.get("Version") == "3.0"
    series = root.find("Domain/Grid")
    assert series.get("GridType") == "Collection" and series.get("CollectionType") == "Temporal"
    grids = series.findall("Grid")
    with h5py.File(run_file, "r") as f:
        times = f["frames/time"][()]
        n = f["frames/kind"].shape[0]
        assert len(grids) == len(times) == 3  # t = 0, 0.01, 0.02
        np.testing.assert_array_equal([float(g.find("Time").get("Value")) for g in grids], times)
        heavy = root.iter("DataItem")
        refs = [i for i in heavy if i.get("Format") == "HDF"]
        assert refs
        for item in refs:
            file, path = _heavy(item, folder)
            assert os.path.samefile(file, run_file)
            assert path in f, f"{path} is not in the run file"
            assert f[path].shape == _dims(item)
            number = {"f": "Float", "i": "Int", "u": "UInt"}[f[path].dtype.kind]
            assert (item.get("NumberType"), int(item.get("Precision"))) == (number, f[path].dtype.itemsize)
        for k, grid in enumerate(grids):
            topo = grid.find("Topology")
            assert topo.get("TopologyType") == "Polyvertex" and int(topo.get("NumberOfElements")) == n
            geometry = grid.find("Geometry")
            assert geometry.get("GeometryType") == "XY"
            slab = geometry.find("DataItem")
            assert _selected_shape(slab, f) == (1, n, 2) and _dims(slab) == (n, 2)
            start = [int(v) for v in slab.find("DataItem").text.split()[:3]]
            assert start == [k, 0, 0]  # frame k, not always the first one
            attrs = {a.get("Name"): a for a in grid.findall("Attribute")}
            assert set(attrs) == {"pressure", "velocity", "kind"}
            assert attrs["pressure"].get("AttributeType") == "Scalar"
            slab = attrs["pressure"].find("DataItem")
            assert _selected_shape(slab, f) == (1, n) and _dims(slab) == (n,)
            assert attrs["velocity"].get("AttributeType") == "Vector"
            slab = attrs["velocity"].find("DataItem")
            assert _selected_shape(slab, f) == (1, n, 2) and _dims(slab) == (n, 2)
            assert _dims(attrs["kind"].find("DataItem")) == (n,)
            assert all(a.get("Center") == "Node" for a in attrs.values())


def test_default_path_and_relative_reference(run_file):
    xdmf = write_xdmf(run_file)
    assert xdmf == os.path.splitext(run_file)[0] + ".xdmf"
    item = next(i for i in ET.parse(xdmf).getroot().iter("DataItem") if i.get("Format") == "HDF")
    assert item.text.strip().startswith("hydro.h5:/")  # the pair can be moved together


def test_not_a_run_file_is_rejected(tmp_path):
    bad = str(tmp_path / "bad.h5")
    with h5py.File(bad, "w") as f:
        f["frames/time"] = np.zeros(1)
    with pytest.raises(RunFileError, match="not an mpsjax run file.*frames/position"):
        write_xdmf(bad)


def test_vtk_xdmf_reader_reads_the_frames(run_file, tmp_path):
    """Only where VTK is installed (not a dependency): the values ParaView's XDMF reader gets."""
    xdmf2 = pytest.importorskip(
        "vtkmodules.vtkIOXdmf2",
        reason="VTK is not a dependency (a 100 MB wheel for one check); the XML and dataset checks above run "
               "everywhere; `pip install vtk` runs this one too. Last run with VTK: passed, 2026-12-22 (twice) and 2026-12-24 (VTK 9.7.2)")
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as pipeline

    reader = xdmf2.vtkXdmfReader()
    reader.SetFileName(write_xdmf(run_file, str(tmp_path / "vtk.xdmf")))
    reader.UpdateInformation()
    steps = reader.GetOutputInformation(0).Get(pipeline.TIME_STEPS())
    reader.UpdateTimeStep(steps[2])
    out = reader.GetOutputDataObject(0)
    with h5py.File(run_file, "r") as f:
        np.testing.assert_allclose(steps, f["frames/time"][()])
        np.testing.assert_array_equal(vtk_to_numpy(out.GetPoints().GetData())[:, :2], f["frames/position"][2])
        velocity = vtk_to_numpy(out.GetPointData().GetVectors())
        np.testing.assert_array_equal(velocity[:, :2], f["frames/velocity"][2])
        assert np.all(velocity[:, 2] == 0)
        np.testing.assert_array_equal(vtk_to_numpy(out.GetPointData().GetArray("pressure")),
                                      f["frames/pressure"][2])
        np.testing.assert_array_equal(vtk_to_numpy(out.GetPointData().GetArray("kind")), f["frames/kind"][()])
