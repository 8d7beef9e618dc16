"""examples/learn_hover: the seeded evolution strategy learns a hover policy that beats the
thesis PI-D and a random policy on episodes it was not trained on, in a short budget."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import quadsim.gym  # noqa: F401

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "learn_hover"
pytestmark = pytest.mark.native


@pytest.fixture(scope="module")
def learn():
    sys.path.insert(0, str(EXAMPLE))
    try:
        import learn as module
        yield module
    finally:
        sys.path.remove(str(EXAMPLE))


def test_learned_policy_beats_the_thesis_pid_and_a_random_policy(learn) -> None:
    """8 generations of 16 candidates (seed 0, ~3 s CPU): on 16 new starts the learned policy's
    mean return (of 5.5 at most over the 5 s) is 3.16 against 2.59 for the thesis PI-D (W = 0:
    it holds altitude but has no horizontal position loop) and -0.69 for uniform random
    actions (they tumble and crash). Asserted margins: 0.3 above the PI-D (half the measured
    gain: the run is seeded, the margin guards against a search that no longer improves) and
    3 above random."""
    w, history = learn.train(8, pairs=8, log=lambda _: None)
    assert w.shape == (4, learn.N_FEATURES) and np.all(w[learn.MASK == 0] == 0.0)
    scores = learn.compare(w, list(range(2000, 2016)))
    learned, pid, rand = (scores[k].mean() for k in ("learned", "thesis PI-D", "random"))
    assert learned > pid + 0.3
    assert learned > rand + 3.0
    # the same seed trains the same policy, bit for bit
    w2, history2 = learn.train(8, pairs=8, log=lambda _: None)
    np.testing.assert_array_equal(w, w2)
    assert history == history2
