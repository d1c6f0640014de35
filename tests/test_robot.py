"""The PUMA 600 model against the paper's closed forms (Section III) and independent computations."""

from __future__ import annotations

import math
import runpy
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from amfc_pin import AmfcPinError, load_puma600, puma600_urdf_path
from amfc_pin.plant.puma600 import check_inertias

ROOT = Path(__file__).resolve().parents[1]

# Table I, typed again here (not imported) so the closed forms check the URDF through another path.
M1, M2, M3 = 2.27, 15.91, 11.36  # [kg]
X2, Z3 = -0.216, 0.216  # [m] centres of mass of links 2 and 3 in their own frames
J1 = (0.00376, 0.00376, 0.0169)  # [kg·m²] ∫x², ∫y², ∫z² of link 1 about frame 1's origin
J2 = (0.9897, 0.1237, 0.1237)
J3 = (0.0074, 0.0074, 0.7067)
A2, D2 = 0.4318, 0.14909  # [m] DH (READING.md)
G = 9.81  # [m/s²]
N_CONFIGS = 200


def paper_g2(q: np.ndarray) -> float:
    """Section III's g2 = -(a2 m3 + a2 m2 + m2 x2) C2 g - m3 z3 S23 g [N·m]."""
    return -(A2 * M3 + A2 * M2 + M2 * X2) * math.cos(q[1]) * G - M3 * Z3 * math.sin(q[1] + q[2]) * G


def paper_d11(q: np.ndarray) -> float:
    """Section III's d11 as READING.md reads it (J_344 d2², not J_334 d2²) [kg·m²]."""
    j111, _, j133 = J1
    j211, j222, j233 = J2
    j311, j322, j333 = J3
    j214, j234, j244 = M2 * X2, 0.0, M2
    j334, j344 = M3 * Z3, M3
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
    return (
        j111 + j133 + j233 + 2 * j234 * D2 + j244 * D2**2 + j322 + j333 + j344 * D2**2
        + (j211 + 2 * j214 * A2 + j244 * A2**2 + j344 * A2**2) * c2**2
        + j222 * s2**2 + (j311 - j333) * c23**2 + 2 * j334 * A2 * c2 * s23
    )  # fmt: skip


@pytest.fixture
def configs(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-math.pi, math.pi, size=(N_CONFIGS, 3))


def test_gravity_equals_paper_g2(configs: np.ndarray) -> None:
    model = load_puma600()
    data = model.createData()
    scale = (A2 * (M2 + M3) + M2 * abs(X2) + M3 * Z3) * G  # largest |g2| term [N·m]
    for q in configs:
        g = pin.computeGeneralizedGravity(model, data, q)
        # 1e-9 relative: the same physics by two routes, so only round-off differs; the absolute floor,
        # 1e-13 of the torque scale (~1e-11 N·m), is round-off where g2 crosses zero.
        assert g[1] == pytest.approx(paper_g2(q), rel=1e-9, abs=1e-13 * scale), q


def test_inertia_d11_equals_paper(configs: np.ndarray) -> None:
    model = load_puma600()
    data = model.createData()
    for q in configs:
        d11 = pin.crba(model, data, q)[0, 0]
        assert d11 == pytest.approx(paper_d11(q), rel=1e-9), q


def test_paper_poses_are_flat_and_raised() -> None:
    """(-60°, -180°, 90°): both arms horizontal; (-120°, -135°, 135°): lower arm 45° up, upper arm vertical."""
    model = load_puma600()
    data = model.createData()
    wrist = model.getFrameId("wrist_centre")

    def points(q_deg: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pin.framesForwardKinematics(model, data, np.radians(q_deg))
        return data.oMi[2].translation.copy(), data.oMi[3].translation.copy(), data.oMf[wrist].translation.copy()

    shoulder, elbow, wc = points((-60, -180, 90))
    assert elbow[2] == pytest.approx(shoulder[2], abs=1e-12)
    assert wc[2] == pytest.approx(shoulder[2], abs=1e-12)
    assert np.linalg.norm(elbow - shoulder) == pytest.approx(math.hypot(A2, D2), rel=1e-12)
    shoulder, elbow, wc = points((-120, -135, 135))
    lower = elbow - shoulder
    horizontal = math.sqrt(lower[0] ** 2 + lower[1] ** 2 - D2**2)  # remove the d2 offset along the axis
    assert math.degrees(math.atan2(lower[2], horizontal)) == pytest.approx(45.0, abs=1e-9)
    np.testing.assert_allclose(wc[:2], elbow[:2], atol=1e-12)
    assert wc[2] - elbow[2] == pytest.approx(0.43307, rel=1e-12)


def test_gravity_points_down() -> None:
    np.testing.assert_array_equal(load_puma600().gravity.linear, [0.0, 0.0, -9.81])


@pytest.mark.parametrize("payload", [0.5, 2.5, 5.0])
def test_payload_is_a_point_mass_at_the_wrist(payload: float, rng: np.random.Generator) -> None:
    """τ(p) - τ(0) = J_vᵀ p (J_v q̈ + J̇_v q̇ - g), the point mass's own Newton-Euler, via its Jacobian."""
    loaded, empty = load_puma600(payload), load_puma600(0.0)
    dl, de = loaded.createData(), empty.createData()
    wrist = empty.getFrameId("wrist_centre")
    for _ in range(50):
        q, qd, qdd = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3), rng.uniform(-5, 5, 3)
        delta = pin.rnea(loaded, dl, q, qd, qdd) - pin.rnea(empty, de, q, qd, qdd)
        pin.forwardKinematics(empty, de, q, qd, qdd)
        pin.computeJointJacobians(empty, de, q)
        pin.updateFramePlacements(empty, de)
        jv = pin.getFrameJacobian(empty, de, wrist, pin.LOCAL_WORLD_ALIGNED)[:3]
        acc = pin.getFrameClassicalAcceleration(empty, de, wrist, pin.LOCAL_WORLD_ALIGNED).linear
        expected = jv.T @ (payload * (acc - empty.gravity.linear))
        np.testing.assert_allclose(delta, expected, rtol=1e-10, atol=1e-10 * payload * 10.0)
        # Inertia: M(p) - M(0) = p J_vᵀ J_v.
        dm = pin.crba(loaded, dl, q) - pin.crba(empty, de, q)
        np.testing.assert_allclose(dm, payload * jv.T @ jv, rtol=1e-10, atol=1e-12)


def test_zero_payload_is_the_urdf() -> None:
    model = load_puma600(0.0)
    assert sum(model.inertias[i].mass for i in range(1, 4)) == pytest.approx(2.27 + 15.91 + 11.36, rel=1e-15)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), "2", True])
def test_bad_payload_is_refused(bad: object) -> None:
    with pytest.raises(AmfcPinError, match="payload"):
        load_puma600(bad)  # type: ignore[arg-type]


def test_link_inertias_are_physical() -> None:
    model = load_puma600()
    check_inertias(model)  # raises on the first bad link
    for i in range(1, model.njoints):
        moments = np.linalg.eigvalsh(model.inertias[i].inertia)
        assert moments.min() > 0
        a, b, c = moments
        assert a + b >= c


def test_non_physical_inertia_names_the_link() -> None:
    model = load_puma600()
    model.inertias[2] = pin.Inertia(15.91, np.zeros(3), np.diag([1.0, 0.1, 0.1]))
    with pytest.raises(AmfcPinError, match=r"joint2.*triangle"):
        check_inertias(model)


def test_committed_urdf_is_the_generator_output() -> None:
    generator = ROOT / "tools" / "make_puma600_urdf.py"
    if not generator.exists():
        pytest.skip("needs the source tree")
    text = runpy.run_path(str(generator))["puma600_urdf"]()
    assert (ROOT / "models" / "puma600.urdf").read_text(encoding="utf-8") == text
    assert puma600_urdf_path().read_text(encoding="utf-8") == text
