import numpy as np
import scipy.linalg as sl

from armbench import discretize, jacobian, paper_model


def _zoh_reference(model, dt):
    n, m = model.B.shape[0], model.B.shape[1] + model.E.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = model.A * dt
    aug[:n, n:] = np.hstack([model.B, model.E]) * dt
    ex = sl.expm(aug)
    return ex[:n, :n], ex[:n, n:]


def test_zoh_matches_scipy_expm():
    for model in (jacobian(), jacobian(x=(0.3, 0.5, 1.0, -0.4))):
        d = discretize(model, 0.01)
        Ad, BEd = _zoh_reference(model, 0.01)
        assert np.allclose(d.A, Ad, atol=1e-12)
        assert np.allclose(np.hstack([d.B, d.E]), BEd, atol=1e-12)


def test_paper_model_as_printed_and_its_forensics():
    m = paper_model()
    assert m.A[1, 1] == -2.70e6 and m.A[3, 1] == 7.90e6
    # the printed B's velocity block is indefinite (SPEC section 6)
    blk = m.B[[1, 3]]
    assert np.isclose(np.linalg.det(blk), -9083, rtol=1e-3)
    d = discretize(m, 0.01)
    Ad, _ = _zoh_reference(m, 0.01)
    assert np.allclose(d.A, Ad, rtol=1e-9, atol=1e-12)
