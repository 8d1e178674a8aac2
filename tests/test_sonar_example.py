"""The chapter's sonar example: the sonar-to-plane model, the line-tracking controller, the fusion demo."""

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation.jacobians import check_jacobians, numerical_jacobian
from locmap.models.control import FeedbackLinearizing, StraightLine, cross_track_error
from locmap.models.drives import DifferentialDrive
from locmap.models.sonar import SonarToPlane, distance_jacobians, distances, visibility
from locmap.pipelines.demo_sonar import ESTIMATORS, SonarScenario, sonar_section


@pytest.mark.parametrize("seed", range(6))
def test_sonar_jacobian_against_finite_differences(seed):
    rng = np.random.default_rng(seed)
    mount = (rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-np.pi, np.pi))
    plane = (rng.uniform(0.5, 5.0), rng.uniform(-np.pi, np.pi))
    x = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi)])
    assert check_jacobians(SonarToPlane(mount, plane), x).passed


def test_batched_jacobians_match_finite_differences():
    rng = np.random.default_rng(1)
    mounts = rng.uniform(-0.3, 0.3, (3, 3))
    planes = np.column_stack([rng.uniform(1, 4, 2), rng.uniform(-np.pi, np.pi, 2)])
    poses = rng.uniform(-1, 1, (5, 3))
    J = distance_jacobians(poses, mounts, planes)
    assert J.shape == (5, 3, 2, 3)
    for k, x in enumerate(poses):
        num = numerical_jacobian(lambda p: distances(p, mounts, planes).ravel(), x)
        assert np.allclose(J[k].reshape(6, 3), num, atol=1e-8)


def test_sonar_distance_closed_forms():
    # wall x = 3 seen straight ahead from the origin
    assert SonarToPlane((0.0, 0.0, 0.0), (3.0, 0.0)).h(np.zeros(3)) == pytest.approx([3.0])
    # robot at (1, 0) facing +y, sonar 0.2 m ahead of it: world (1, 0.2); wall y = 2
    s = SonarToPlane((0.2, 0.0, 0.0), (2.0, np.pi / 2))
    x = np.array([1.0, 0.0, np.pi / 2])
    assert s.h(x) == pytest.approx([1.8])
    assert s.visible(x)
    assert not s.visible(np.array([1.0, 0.0, -np.pi / 2]))  # facing away
    tilt = np.deg2rad(20.0)  # outside a 30 degree beam, inside a 50 degree one
    assert not s.visible(x + [0, 0, tilt])
    assert SonarToPlane((0.2, 0.0, 0.0), (2.0, np.pi / 2), beam=np.deg2rad(50)).visible(x + [0, 0, tilt])
    # a wall behind the sonar (negative distance) is not seen even when the angle fits
    assert not visibility(np.array([0.0, 3.0, np.pi / 2]), [[0, 0, 0]], [[2.0, np.pi / 2]], 0.5)[0, 0]


def test_sonar_user_errors():
    with pytest.raises(InputError, match="mount"):
        SonarToPlane((0.0, 0.0), (1.0, 0.0))
    with pytest.raises(InputError, match="beam"):
        SonarToPlane((0.0, 0.0, 0.0), (1.0, 0.0), beam=0.0)
    with pytest.raises(InputError, match="planes"):
        distances(np.zeros(3), [[0, 0, 0]], [[1.0, 0.0, 0.0]])


def test_controller_error_follows_the_closed_loop_pd_dynamics():
    """Under (12.93) the position error obeys e'' + kd e' + kp e = 0: with kp = 1, kd = 2 (critically
    damped) e(t) = (e0 + (e0' + e0) t) exp(-t)."""
    drive = DifferentialDrive(wheel_base=0.4)
    line = StraightLine(np.deg2rad(30.0), 0.25)
    ctrl = FeedbackLinearizing(kp=1.0, kd=2.0)
    dt, steps = 2e-3, 5000
    x, xi = np.array([0.0, -0.3, 0.0]), 0.05
    p_d, v_d, _ = line.at(0.0)
    e0 = p_d - x[:2]
    de0 = v_d - xi * np.array([np.cos(x[2]), np.sin(x[2])])
    cross, err = [], []
    for k in range(steps):
        p_d, v_d, a_d = line.at(k * dt)
        a, omega = ctrl.command(x, xi, p_d, v_d, a_d)
        x = drive.f(x, drive.inverse(np.array([xi * dt, omega * dt])))
        xi += a * dt
        cross.append(cross_track_error(x[:2], line))
        err.append(line.at((k + 1) * dt)[0] - x[:2])
    t = dt * np.arange(1, steps + 1)[:, None]
    expected = (e0 + (de0 + e0) * t) * np.exp(-t)
    assert np.max(np.abs(np.array(err) - expected)) < 0.01 * np.max(np.abs(e0))
    cross = np.abs(cross)
    assert cross[-1] < 0.005 * cross[0] and xi == pytest.approx(0.25, abs=0.01)


def test_controller_checks_its_gains():
    with pytest.raises(InputError, match="kp"):
        FeedbackLinearizing(kp=-1.0)


@pytest.fixture(scope="module")
def demo():
    return sonar_section(np.random.default_rng(3), SonarScenario(duration=20.0, particles=500))


def test_fusion_beats_odometry_and_decentralized_equals_joint(demo):
    sec, m = demo
    assert m["ekf_pos_rmse_m"] < 0.2 * m["odometry_pos_rmse_m"]
    assert m["ekf_pos_rmse_m"] < 0.05
    assert m["pf_pos_rmse_m"] < 0.2 * m["odometry_pos_rmse_m"]
    assert m["decentralized_vs_ekf_max_m"] < 1e-9
    assert m["cross_track_rms_last_10s_m"] < 0.05
    assert m["sonar_readings"] > 100
    assert 1.0 < m["ekf_nees_mean"] < 6.0  # 3 dof; epochs of one run are correlated, so a loose band


def test_section_has_table_and_figures(demo):
    sec, m = demo
    assert len(sec.tables[0]) == 1 + len(ESTIMATORS)
    assert [stem for stem, _, _ in sec.figures] == ["sonar_trajectory", "sonar_errors"]
    assert "wheelbase 0.4 m" in " ".join(sec.paragraphs)
    assert all(np.isfinite(v) for v in m.values())
