"""The shipped URDF is the generator's output and agrees with the Python hand model."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rsc_description import JOINT_NAMES, PAD_NAMES, default_hand, urdf_path
from rsc_description.generate_urdf import generate


def test_shipped_urdf_is_generated_from_handspec():
    assert urdf_path().read_text() == generate(), "run: python -m rsc_description.generate_urdf"


def test_pinocchio_joint_order_and_limits_match():
    model = pin.buildModelFromUrdf(str(urdf_path()))
    assert tuple(model.names[1:]) == JOINT_NAMES
    lo, hi = default_hand().torque_limits()
    np.testing.assert_allclose(model.effortLimit, hi)
    np.testing.assert_allclose(-model.effortLimit, lo)


def test_pad_frames_face_the_palm_centre_when_straight():
    model = pin.buildModelFromUrdf(str(urdf_path()))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    for pad in PAD_NAMES:
        oMp = data.oMf[model.getFrameId(f"{pad}_pad")]
        radial = -oMp.translation[:2] / np.linalg.norm(oMp.translation[:2])
        np.testing.assert_allclose(oMp.rotation[:2, 2], radial, atol=1e-9)
        np.testing.assert_allclose(oMp.rotation[:, 0], [0, 0, 1], atol=1e-9)


@pytest.mark.parametrize("s", [-0.007, -0.002, 0.0, 0.0035, 0.008])
def test_pad_surface_roundtrip_and_unit_normals(s):
    pad = default_hand().pad
    p = pad.surface_point(0.004, s)
    u, s2 = pad.surface_coords(p)
    assert u == pytest.approx(0.004) and s2 == pytest.approx(s)
    n = pad.surface_normal(s)
    assert np.linalg.norm(n) == pytest.approx(1.0)
    # The normal is radial to the pad's cylinder axis (0, 0, -R).
    radial = p - np.array([p[0], 0.0, -pad.radius])
    np.testing.assert_allclose(n, radial / np.linalg.norm(radial), atol=1e-12)


def test_taxel_grid_is_centred_with_pitch():
    pad = default_hand().pad
    u, s = pad.taxel_uv()
    assert u.shape == (pad.rows, pad.cols)
    assert u.mean() == pytest.approx(0.0) and s.mean() == pytest.approx(0.0)
    assert np.diff(u[:, 0]) == pytest.approx(np.full(pad.rows - 1, pad.pitch))
