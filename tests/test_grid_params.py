import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planner.errors import ParamError
from planner.grid import GridSpec
from planner.params import Params, parse_param_assignment, validate_params


@given(
    res=st.floats(0.01, 1.0),
    ox=st.floats(-100, 100),
    oy=st.floats(-100, 100),
    r=st.integers(0, 199),
    c=st.integers(0, 299),
)
def test_cell_world_round_trip(res, ox, oy, r, c):
    spec = GridSpec(res, ox, oy, 200, 300)
    xy = spec.cell_to_world(np.array([r, c]))
    assert tuple(spec.world_to_cell(xy)) == (r, c)


def test_row_grows_with_y_and_origin_is_lower_left():
    spec = GridSpec(0.5, -1.0, 2.0, 4, 6)
    assert tuple(spec.world_to_cell(np.array([-0.99, 2.01]))) == (0, 0)
    assert tuple(spec.world_to_cell(np.array([-0.99, 3.6]))) == (3, 0)
    assert spec.extent_xy_m() == (-1.0, 2.0, 2.0, 4.0)


def test_params_defaults_are_the_papers():
    p = Params()
    assert p.coverage_threshold == 0.95
    assert p.frontier_cluster_distance_m == 0.25 and p.frontier_min_cluster_size == 13
    assert p.replan_free_area_m2 == 100 and p.replan_target_shift_m == 5
    assert p.camera_pan_positions == 7 and p.camera_hfov_deg == 57 and p.max_incidence_deg == 80
    assert (p.depth_min_range_m, p.depth_max_range_m) == (0.5, 8.0)


def test_param_errors_name_the_parameter_and_range():
    with pytest.raises(ParamError, match=r"coverage_threshold.*allowed range 0.0 to 1.0"):
        Params().with_updates({"coverage_threshold": 1.5})
    with pytest.raises(ParamError, match="unknown parameter"):
        Params().with_updates({"no_such_thing": 1})
    with pytest.raises(ParamError, match="depth_min_range_m"):
        validate_params({"depth_min_range_m": 9.0, "depth_max_range_m": 8.0})
    with pytest.raises(ParamError, match="unknown parameter"):
        parse_param_assignment("bogus=3")


def test_set_accepts_strings_from_the_cli():
    name, raw = parse_param_assignment("frontier_min_cluster_size=20")
    assert Params().with_updates({name: raw}).frontier_min_cluster_size == 20
