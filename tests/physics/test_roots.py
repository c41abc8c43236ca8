"""The contact-time solver against dense sampling, compiled as the simulator compiles it."""

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import physics  # noqa: F401  (configures JAX: float64)
from physics.roots import quartic_first_contact

TIME_TOL = 1e-9  # s: contact times agree with the sampled crossing to the sampling step's error
DIST = 0.0572  # m: two ball radii


def sampled_first_contact(p0, p1, p2, dist, horizon, n=400_001):
    t = np.linspace(0.0, horizon, n)
    p = p0[None] + p1[None] * t[:, None] + p2[None] * t[:, None] ** 2
    inside = np.nonzero(np.hypot(p[:, 0], p[:, 1]) <= dist)[0]
    return t[inside[0]] if len(inside) else np.inf, t[1] - t[0]


@jax.jit
def solve(p0, p1, p2, h):
    return quartic_first_contact(p0, p1, p2, DIST, h, 1e-9)


def test_converged_newton_keeps_its_root():
    # A real case: one-sided Newton steps converge on the closest approach while the bracket stays
    # wide; a rounding-level step then pointed backwards and the old solver bisected the root away
    # and missed a contact that the two balls then overlapped through.
    p0 = np.array([[0.764575045275116, 0.06266583892966693]])
    p1 = np.array([[-3.2846661610549046, -0.3524446623145856]])
    p2 = np.array([[0.980690828537337, -0.0042413232312463285]])
    h = np.array([0.45677885546380304])
    t = float(solve(p0, p1, p2, h)[0])
    want, step = sampled_first_contact(p0[0], p1[0], p2[0], DIST, h[0])
    assert abs(t - want) <= step + TIME_TOL


finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0, **finite), min_size=2, max_size=2),
    st.lists(st.floats(-6.0, 6.0, **finite), min_size=2, max_size=2),
    st.lists(st.floats(-2.0, 2.0, **finite), min_size=2, max_size=2),
    st.floats(0.01, 2.0),
)
def test_first_contact_matches_sampling(p0, p1, p2, h):
    p0, p1, p2 = (np.array(x) for x in (p0, p1, p2))
    gap = np.hypot(*p0)
    if gap <= DIST + 1e-6:  # start apart: pushed out along its direction (or +x)
        p0 = (p0 / gap if gap > 0 else np.array([1.0, 0.0])) * (DIST + 0.01)
    t = float(solve(jnp.asarray(p0)[None], jnp.asarray(p1)[None], jnp.asarray(p2)[None],
                    jnp.asarray([h]))[0])
    want, step = sampled_first_contact(p0, p1, p2, DIST, h, n=200_001)
    if np.isinf(want):
        # A graze thinner than the sampling can see is allowed; otherwise no contact.
        if np.isfinite(t):
            p = p0 + p1 * t + p2 * t * t
            assert np.hypot(*p) <= DIST + 1e-9
    else:
        assert abs(t - want) <= step + TIME_TOL
