"""The knee's label check: every missing label named with what it should hold, before any long stage."""

import numpy as np
import pytest

from articular.errors import InputError
from articular.geometry.knee import check_knee_labels
from articular.io.labelmap import LabelMap


def _map(labels) -> LabelMap:
    a = np.zeros((6, 6, 6), np.uint8)
    for k, v in enumerate(labels):
        a[k % 6, k // 6, 0] = v
    return LabelMap(a, np.eye(4), None, "LPS")


def test_a_complete_knee_passes():
    assert check_knee_labels(_map([1, 2, 3, 5, 6, 8, 4, 7])).labels.shape == (6, 6, 6)


@pytest.mark.parametrize("labels, named", [
    ([1, 5, 6, 8], ["2 (tibial cartilage", "3 (tibial cartilage"]),
    ([1, 2, 3, 5, 6], ["8 (fibula"]),
    ([2, 3, 5, 6, 8], ["1 (femoral cartilage)"]),
])
def test_missing_labels_are_named(labels, named):
    with pytest.raises(InputError) as exc:
        check_knee_labels(_map(labels))
    for text in named:
        assert text in str(exc.value)
    assert "labels present" in str(exc.value)
