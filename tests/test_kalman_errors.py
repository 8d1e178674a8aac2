"""User mistakes in the linear estimation core raise InputError naming the argument, not a numpy traceback."""

from __future__ import annotations

import numpy as np
import pytest

from locmap import Gaussian, InputError
from locmap.estimation import information, kalman
from locmap.estimation.linear_gaussian import LinearGaussianModel, constant_velocity, simulate
from locmap.estimation.smoother import rts_smooth, run_kalman

B2 = Gaussian(np.zeros(2), np.eye(2))
I2 = np.eye(2)
CV = constant_velocity()
B4 = Gaussian(np.zeros(4), np.eye(4))
RUN = run_kalman(CV, np.zeros((5, 2)), B4)

CASES = {
    "predict F shape": (lambda: kalman.predict(B2, np.eye(3), I2), "F must have shape"),
    "predict Q asymmetric": (lambda: kalman.predict(B2, I2, [[1.0, 0.5], [0.0, 1.0]]), "Q must be symmetric"),
    "predict u without B": (lambda: kalman.predict(B2, I2, I2, u=[1.0]), "u was given without B"),
    "predict u length": (lambda: kalman.predict(B2, I2, I2, B=np.ones((2, 1)), u=[1.0, 2.0]), "u must have"),
    "predict not a belief": (lambda: kalman.predict((np.zeros(2), I2), I2, I2), "belief must be"),
    "update z length": (lambda: kalman.update(B2, [1.0, 2.0, 3.0], I2, I2), "z must have length 2"),
    "update z column": (lambda: kalman.update(B2, np.zeros((2, 1)), I2, I2), "z must be a 1-D"),
    "update H columns": (lambda: kalman.update(B2, [1.0], np.ones((1, 3)), [[1.0]]), "H must have shape"),
    "update R shape": (lambda: kalman.update(B2, [1.0, 2.0], I2, [[1.0]]), "R must have shape"),
    "update R nan": (lambda: kalman.update(B2, [1.0], [[1.0, 0.0]], [[np.nan]]), "R contains NaN"),
    "update R not PD": (lambda: kalman.update(B2, [1.0], [[1.0, 0.0]], [[-5.0]]), "not positive definite"),
    "update form": (lambda: kalman.update(B2, [1.0, 2.0], I2, I2, form="fast"), "form must be one of"),
    "update gate": (lambda: kalman.update(B2, [1.0, 2.0], I2, I2, gate=1.5), "gate probability"),
    "alternative singular P": (
        lambda: kalman.update(
            Gaussian(np.zeros(2), np.diag([1.0, 0.0])), [1.0], [[1.0, 0.0]], [[1.0]], "alternative"
        ),
        "positive definite prior",
    ),
    "ahead steps": (lambda: kalman.predict_ahead(B2, I2, I2, 0), "steps must be at least 1"),
    "ahead steps type": (lambda: kalman.predict_ahead(B2, I2, I2, 2.5), "steps must be an integer"),
    "ahead u rows": (
        lambda: kalman.predict_ahead(B2, I2, I2, 3, B=np.ones((2, 1)), u=np.ones((2, 1))),
        "u must have shape",
    ),
    "steady kind": (lambda: kalman.steady_state_covariance(CV.F, CV.H, CV.Q, CV.R, "final"), "kind must be"),
    "filter H": (lambda: kalman.KalmanFilter(I2, np.ones((1, 3)), I2, [[1.0]], B2), "H must have shape"),
    "filter R not PD": (lambda: kalman.KalmanFilter(I2, I2, I2, np.zeros((2, 2)), B2), "R must be positive"),
    "filter form": (lambda: kalman.KalmanFilter(I2, I2, I2, I2, B2, form="alternative"), "form must be"),
    "filter z": (
        lambda: kalman.KalmanFilter(I2, I2, I2, I2, B2).update([1.0, 2.0, 3.0]),
        r"z must have shape",
    ),
    "filter u without B": (
        lambda: kalman.KalmanFilter(I2, I2, I2, I2, B2).predict([1.0]),
        "has no B",
    ),
    "filter u length": (
        lambda: kalman.KalmanFilter(I2, I2, I2, I2, B2, B=np.ones((2, 1))).predict([1.0, 2.0]),
        r"u must have shape \(1,\)",
    ),
    "filter nis before update": (lambda: kalman.KalmanFilter(I2, I2, I2, I2, B2).nis, "no update"),
    "info Y shape": (lambda: information.InformationBelief(np.zeros(2), np.eye(3)), "Y must have shape"),
    "info to_gaussian singular": (
        lambda: information.to_gaussian(information.InformationBelief(np.zeros(2), np.zeros((2, 2)))),
        "not positive definite",
    ),
    "info update z": (
        lambda: information.update(information.to_information(B2), [1.0], I2, I2),
        "z must have length 2",
    ),
    "info predict singular F": (
        lambda: information.predict(information.to_information(B2), np.zeros((2, 2)), I2),
        "invertible F",
    ),
    "model F square": (lambda: LinearGaussianModel(np.ones((2, 3)), I2, I2, I2), "F must have shape"),
    "model R size": (lambda: LinearGaussianModel(I2, np.ones((1, 2)), I2, I2), "R must have shape"),
    "cv dt": (lambda: constant_velocity(dt=0.0), "dt must be positive"),
    "cv dim": (lambda: constant_velocity(dim=0), "dim must be"),
    "simulate rng": (lambda: simulate(CV, B4, 5, 42), "rng must be"),
    "simulate prior dim": (lambda: simulate(CV, B2, 5, np.random.default_rng(0)), "x0_belief must be"),
    "simulate us": (lambda: simulate(CV, B4, 5, np.random.default_rng(0), us=np.ones((4, 1))), "no B"),
    "run zs": (lambda: run_kalman(CV, np.zeros((5, 3)), B4), "zs must have shape"),
    "run us": (lambda: run_kalman(CV, np.zeros((5, 2)), B4, us=np.ones((4, 1))), "no B"),
    "smooth covs": (
        lambda: rts_smooth(RUN.means_f, RUN.covs_f[:-1], RUN.means_p, RUN.covs_p, CV.F),
        r"covs_f must have shape \(5, 4, 4\)",
    ),
    "smooth F": (
        lambda: rts_smooth(RUN.means_f, RUN.covs_f, RUN.means_p, RUN.covs_p, np.eye(3)),
        "F must have shape",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_user_mistake_raises_input_error(case):
    call, message = CASES[case]
    with pytest.raises(InputError, match=message):
        call()
