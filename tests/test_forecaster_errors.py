"""A published 22-joint model wrapped by :class:`~hri_envs.forecasting.joint_models.JointModelForecaster`
that fails says which forecaster, which call and (for NaN) which forecast frame."""

from __future__ import annotations

import numpy as np
import pytest

from hri_envs.forecasting.joint_models import JointModelError, JointModelForecaster

HISTORY = np.zeros((2, 30, 32, 3), np.float32)


def test_a_model_that_raises_is_named_with_the_call():
    def broken(x):
        raise IndexError("index 66 is out of bounds for axis 2 with size 66")

    with pytest.raises(JointModelError) as caught:
        JointModelForecaster(broken, input_len=50, name="my_ltd").predict(HISTORY, 25)
    message = str(caught.value)
    assert message.startswith("my_ltd: the model raised IndexError: index 66 is out of bounds")
    assert "input (2, 50, 66) float32" in message and "from frame 1" in message
    assert isinstance(caught.value.__cause__, IndexError)  # the model's own traceback is kept


def test_a_nan_forecast_names_its_frame_window_and_joint():
    calls = []

    def nan_in_the_second_chunk(x):
        calls.append(x.shape)
        y = np.repeat(x[:, -1:], 10, axis=1)
        if len(calls) == 2:
            y[1, 3, 7] = np.nan  # forecast frame 10 + 4 = 14, window 1, joint 2, coordinate y
        return y

    with pytest.raises(ValueError) as caught:
        JointModelForecaster(nan_in_the_second_chunk, name="siMLPe").predict(HISTORY, 25)
    message = str(caught.value)
    assert message.startswith("siMLPe: the model returned NaN or infinite positions (1 values), the first at")
    assert "forecast frame 14 of 25 (window 1, joint 2, coordinate y)" in message and "call 2" in message
