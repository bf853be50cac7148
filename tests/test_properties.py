"""Hypothesis properties."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavspoof_env.core import estimator, model
from uavspoof_env.core.consensus import adjacency_matrix
from uavspoof_env.sim.actions import z_from_action, z_to_action

M = model.system_matrices(0.1)


@settings(max_examples=40, deadline=None)
@given(
    modes=st.lists(st.booleans(), min_size=50, max_size=400),
    sw=st.tuples(*[st.floats(0.0, 0.2)] * 4),
    sg=st.floats(0.05, 5.0),
    si=st.floats(1e-4, 0.1),
)
def test_covariance_stays_symmetric_positive_definite(modes, sw, sg, si):
    Sw = np.diag(sw)
    Sy = np.diag([sg, sg, si, si])
    P = np.eye(4)
    for gps in modes:
        K = estimator.gain(P, np.array(gps), M["A"], M["C"], M["D"], Sw, Sy)
        P = estimator.update_covariance(P, K, M["A"], M["C"], M["D"], Sw, Sy)
        assert np.array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0


@given(st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=2), st.floats(0.1, 10))
def test_clip_norm_bound_and_direction(v, bound):
    v = np.array(v)
    c = model.clip_norm(v, bound)
    assert np.array_equal(c, model.clip_norm_xy(*v, bound))  # the array form is the scalar one, elementwise
    assert np.linalg.norm(c) <= bound * (1 + 1e-12)
    if np.linalg.norm(v) > 1e-9:
        assert np.dot(c, v) >= 0


def test_clip_norm_skips_the_square_root_only_where_it_cannot_act():
    """At the rim of the disk, to the last bits: the form that tests ``x^2 + y^2 > bound^2`` before
    taking the square root gives what taking it first gives."""
    rng = np.random.default_rng(0)

    def sqrt_first(x, y, bound):
        n = np.sqrt(x * x + y * y)
        return (x * (bound / n), y * (bound / n)) if n > bound else (x, y)

    for bound in (1e-6, 0.1, 2.0, 5.0, 7.3, 1e3, *rng.uniform(1e-6, 1e3, 20)):
        theta = rng.uniform(0, 2 * np.pi, 500)
        for scale in (1.0 - 4e-16, 1.0 - 2e-16, 1.0, 1.0 + 2e-16, 1.0 + 4e-16):
            for x, y in zip(bound * scale * np.cos(theta), bound * scale * np.sin(theta)):
                for xx in (x, np.nextafter(x, np.inf), np.nextafter(x, -np.inf)):
                    assert model.clip_norm_xy(xx, y, bound) == sqrt_first(xx, y, bound)


def test_clip_norm_of_an_overflowing_vector_is_the_root_first_result():
    assert model.clip_norm_xy(1e300, 1e300, 1e300) == (0.0, 0.0)  # x^2 + y^2 = inf: bound / inf, as before


@given(st.floats(0.0, 3e-3))
def test_z_action_roundtrip(z):
    top = 3e-3
    assert np.isclose(z_from_action(z_to_action(z, top), top), z, atol=1e-15)


@given(st.integers(2, 50), st.sampled_from(["complete", "ring", "line"]))
def test_graphs_symmetric_without_self_loops(n, graph):
    a = adjacency_matrix(graph, n)
    assert np.array_equal(a, a.T) and np.all(np.diag(a) == 0)
