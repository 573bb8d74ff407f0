import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mss.kinematics import cable_geometry, coupling_from_platform, kinematic_ok, platform_from_coupling

PULLEYS = np.array([[-0.5, -0.5, 3.5], [6.0, -0.5, 3.5], [6.0, 5.5, 3.5], [-0.5, 5.5, 3.5]])
points = arrays(np.float64, (20, 3), elements=st.floats(-2.0, 8.0))


@settings(max_examples=50, deadline=None)
@given(points)
def test_cable_reaches_its_pulley(d):
    cables = cable_geometry(PULLEYS, d)
    reached = d[:, None, :] + cables.lengths[..., None] * cables.directions
    ok = cables.lengths > 1e-6
    np.testing.assert_allclose(reached[ok], np.broadcast_to(PULLEYS, reached.shape)[ok], atol=1e-9)
    rebuilt = np.stack(
        [
            np.cos(cables.inclination) * np.cos(cables.azimuth),
            np.cos(cables.inclination) * np.sin(cables.azimuth),
            np.sin(cables.inclination),
        ],
        axis=-1,
    )
    np.testing.assert_allclose(rebuilt[ok], cables.directions[ok], atol=1e-9)


def test_hand_case_and_mask():
    d = np.array([[-0.5, -0.5, 1.5], [-0.5, -0.5, 3.5], [2.75, 2.5, 0.5]])
    cables = cable_geometry(PULLEYS, d)
    assert cables.lengths[0, 0] == 2.0 and np.allclose(cables.directions[0, 0], [0, 0, 1])
    assert np.isclose(cables.inclination[0, 0], np.pi / 2)
    assert np.isnan(cables.directions[1, 0]).all()
    np.testing.assert_array_equal(kinematic_ok(cables.lengths), [True, False, True])
    np.testing.assert_array_equal(kinematic_ok(cables.lengths, (0.1, 2.5)), [False, False, False])
    np.testing.assert_array_equal(kinematic_ok(cables.lengths, (0.1, 10.0)), [True, False, True])


def test_coupling_offset_round_trip():
    e = np.array([[1.0, 2.0, 0.5]])
    d = platform_from_coupling(e, 0.35)
    np.testing.assert_allclose(d, [[1.0, 2.0, 0.85]])
    np.testing.assert_allclose(coupling_from_platform(d, 0.35), e)


@settings(max_examples=50, deadline=None)
@given(points)
def test_cables_without_angles_equal_cable_geometry(d):
    from mss.kinematics import cables

    d = np.vstack([d, PULLEYS[:1]])  # one point on a pulley: NaN direction
    lean, full = cables(PULLEYS, d), cable_geometry(PULLEYS, d)
    np.testing.assert_array_equal(lean.lengths, full.lengths)
    np.testing.assert_array_equal(lean.directions, full.directions)
    assert lean.directions.shape == (len(d), 4, 3) and np.isnan(lean.directions[-1, 0]).all()
