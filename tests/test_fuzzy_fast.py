"""The max-min fast path of exact inference agrees with the general exact kernel."""

import numpy as np
import pytest

from armbench.controllers.fuzzy import FuzzyGainScheduler
from armbench.controllers.fuzzy.paper import FuzzyDesign, paper_systems


@pytest.mark.parametrize("design", [FuzzyDesign(), FuzzyDesign((-0.7, 0.7), (-40.0, 40.0),
                                                                (10.0, 9e4), (3e3, 3.1e3))])
def test_the_fast_path_equals_the_general_kernel(design):
    rng = np.random.default_rng(4)
    for fis in paper_systems(design):
        assert fis.fast_path and fis.fast_path_reason is None
        (a, b), (c, d) = fis.inputs[0].range, fis.inputs[1].range
        x = np.column_stack([rng.uniform(a - 0.3 * (b - a), b + 0.3 * (b - a), 4000),
                             rng.uniform(c - 0.3 * (d - c), d + 0.3 * (d - c), 4000)])
        x[:50, 0] = np.linspace(a, b, 50)             # set parameters and the range ends
        fast = fis.evaluate(x, path="fast")
        general = fis.evaluate(x, path="general")
        lo, hi = fis.outputs[0].range
        np.testing.assert_allclose(fast, general, rtol=0, atol=1e-12 * (hi - lo))


def test_the_controller_runs_exact_inference_on_the_fast_path():
    assert FuzzyGainScheduler().fast_path
    assert not FuzzyGainScheduler(inference="table").fast_path
