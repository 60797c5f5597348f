"""``evolve`` makes what ``dataclasses.replace`` makes, for every class the servo uses it on."""

import dataclasses

import numpy as np
import pytest

from avs_cli.core.frozen import evolve
from avs_cli.core.step import ServoState
from avs_cli.core.tracker import TrackerState

CLASSES = (ServoState, TrackerState)


@pytest.mark.parametrize("cls", CLASSES)
def test_evolve_is_replace_on_every_field(cls):
    # only frozen dataclasses with nothing to validate or derive on a copy, and no slots
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    assert not hasattr(cls, "__post_init__") and not hasattr(cls, "__slots__")
    fields = dataclasses.fields(cls)
    original = cls(**{f.name: object() for f in fields})  # a distinct object per field
    for changed in fields:
        value = np.arange(3)
        change = {changed.name: value}
        got, expected = evolve(original, **change), dataclasses.replace(original, **change)
        assert type(got) is cls and got is not original
        for f in fields:
            assert getattr(got, f.name) is getattr(expected, f.name)
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(got, changed.name, 0)


def test_evolve_refuses_a_field_the_class_does_not_have():
    state = TrackerState(templates=np.zeros((1, 3, 3)), positions=np.zeros((1, 2)), offsets=np.zeros((1, 2)),
                         tiles=np.zeros((1, 1, 9)))
    with pytest.raises(TypeError, match="no field 'postions'"):
        evolve(state, postions=np.ones((1, 2)))
