"""A user's label file (rows `x y z label`) is read in the mesh file's own units and axes."""
import numpy as np
import pytest

from bigrasp.datasets.stages import transfer_labels
from bigrasp.errors import InputError
from bigrasp.objects.mesh_io import Y_UP_TO_Z_UP

# sampled points of a 20 cm bar along x (metres, z up): right half labelled 1, left half 2
POINTS = np.stack([np.linspace(-0.1, 0.1, 41), np.zeros(41), np.full(41, 0.02)], axis=1)
TRUTH = np.where(POINTS[:, 0] > 0.001, 1, np.where(POINTS[:, 0] < -0.001, 2, 0))


def _write(path, rows_m_zup, units="m", up="z"):
    xyz = rows_m_zup @ Y_UP_TO_Z_UP if up == "y" else rows_m_zup      # back to the file's y-up axes
    xyz = xyz * (1000.0 if units == "mm" else 1.0)
    np.savetxt(path, np.column_stack([xyz, TRUTH]))
    return path


@pytest.mark.parametrize("units, up", [("m", "z"), ("mm", "z"), ("mm", "y"), ("m", "y")])
def test_labels_in_the_files_units_and_axes_land_on_their_points(tmp_path, units, up):
    f = _write(tmp_path / "bar.labels.txt", POINTS, units, up)
    assert (transfer_labels(f, POINTS, units=units, up=up) == TRUTH).all()


def test_labels_written_in_other_units_are_an_error_not_an_unlabelled_object(tmp_path):
    f = _write(tmp_path / "bar.labels.txt", POINTS, units="mm")
    with pytest.raises(InputError, match="own units and axes"):
        transfer_labels(f, POINTS, units="m", up="z")                  # read as metres: 1000x too far


def test_fractional_labels_are_refused(tmp_path):
    f = tmp_path / "bar.labels.txt"
    f.write_text("0 0 0 1.9\n")
    with pytest.raises(InputError, match="whole numbers"):
        transfer_labels(f, POINTS)
