"""ZMP reference from footsteps: knot timing and placement (paper, section 5: the ZMP rests on the
stance foot in single support and moves linearly between feet in double support)."""

from types import SimpleNamespace

import numpy as np
import pytest

from locoqp.planning import (
    ZmpPlanningError,
    zmp_reference_from_footstep_plan,
    zmp_reference_from_footsteps,
    zmp_reference_from_support_points,
)

L0, R0 = np.array([0.0, 0.1]), np.array([0.0, -0.1])


def test_reference_rests_on_stance_foot_in_single_support_and_interpolates_in_double_support():
    landings = np.array([[0.3, 0.1], [0.6, -0.1], [0.6, 0.1]])
    ref = zmp_reference_from_footsteps(landings, L0, R0, first_swing="left", single_support_s=0.8,
                                       double_support_s=0.4, initial_hold_s=0.5, final_hold_s=1.0)
    stance = [R0, landings[0], landings[1]]  # the foot that does not swing
    singles = [p for p in ref.phases if p.kind == "single"]
    assert len(singles) == 3
    for ph, s in zip(singles, stance):
        assert ph.t_end_s - ph.t_begin_s == pytest.approx(0.8)
        for t in np.linspace(ph.t_begin_s, ph.t_end_s, 5):
            assert np.allclose(ref.at(t), s)
    # Double support between single supports: linear from one stance foot to the next.
    t_a, t_b = singles[0].t_end_s, singles[1].t_begin_s
    assert t_b - t_a == pytest.approx(0.4)
    assert np.allclose(ref.at(0.5 * (t_a + t_b)), 0.5 * (stance[0] + stance[1]))
    # Starts between the initial feet, ends between the final feet, at rest for the holds.
    assert np.allclose(ref.knots[0], 0.5 * (L0 + R0)) and np.allclose(ref.at(0.5), 0.5 * (L0 + R0))
    final = 0.5 * (landings[2] + landings[1])
    assert np.allclose(ref.knots[-1], final) and np.allclose(ref.at(ref.end_time - 1.0), final)
    assert ref.end_time == pytest.approx(0.5 + 3 * (0.4 + 0.8) + 0.4 + 1.0)
    assert np.all(np.diff(ref.times) > 0)


def test_first_swing_right_uses_left_foot_as_first_stance():
    ref = zmp_reference_from_footsteps([[0.3, -0.1]], L0, R0, first_swing="right", single_support_s=0.7,
                                       double_support_s=0.3)
    single = [p for p in ref.phases if p.kind == "single"][0]
    assert np.allclose(ref.at(single.t_begin_s + 0.1), L0)
    assert np.allclose(ref.knots[-1], 0.5 * (L0 + np.array([0.3, -0.1])))


def test_footstep_plan_adapter_uses_phase_timing_and_foot_centres():
    pose = lambda x, y: SimpleNamespace(position=np.array([x, y, 0.0]),
                                        polygon_world=lambda poly, x=x, y=y: np.column_stack([poly + [x, y], np.zeros(len(poly))]))
    Lp, Rp, L1 = pose(0.0, 0.1), pose(0.0, -0.1), pose(0.3, 0.1)
    phases = [
        SimpleNamespace(t_begin_s=0.0, t_end_s=1.0, stance=(Lp, Rp), swing=None),
        SimpleNamespace(t_begin_s=1.0, t_end_s=1.8, stance=(Rp,), swing="L"),
        SimpleNamespace(t_begin_s=1.8, t_end_s=2.5, stance=(L1, Rp), swing=None),
    ]
    poly = np.array([[0.17, 0.065], [0.17, -0.065], [-0.09, -0.065], [-0.09, 0.065]])  # centroid x = 0.04
    plan = SimpleNamespace(phases=lambda: phases, limits=SimpleNamespace(foot_polygon=poly))
    ref = zmp_reference_from_footstep_plan(plan)
    assert np.allclose(ref.times, [0.0, 1.0, 1.8, 2.5])
    assert np.allclose(ref.knots, [[0.04, 0.0], [0.04, -0.1], [0.04, -0.1], [0.19, 0.0]])


def test_bad_footstep_input_is_rejected_naming_the_argument():
    with pytest.raises(ValueError, match="single_support_s"):
        zmp_reference_from_footsteps([[0.3, 0.1]], L0, R0, single_support_s=0.0, double_support_s=0.4)
    with pytest.raises(ValueError, match="double_support_s"):
        zmp_reference_from_footsteps([[0.3, 0.1]], L0, R0, single_support_s=0.8, double_support_s=-1)
    with pytest.raises(ValueError, match="landings"):
        zmp_reference_from_footsteps([[0.3, np.nan]], L0, R0, single_support_s=0.8, double_support_s=0.4)
    with pytest.raises(ValueError, match="first_swing"):
        zmp_reference_from_footsteps([[0.3, 0.1]], L0, R0, first_swing="up", single_support_s=0.8, double_support_s=0.4)
    with pytest.raises(ZmpPlanningError, match="initial_zmp"):
        zmp_reference_from_support_points([[0, 0]], initial_zmp=[0], final_zmp=[0, 0], single_support_s=1,
                                          double_support_s=1)
