"""Validation helpers of the trainer: the val-sample subset and the choice of the best epoch."""

from __future__ import annotations

import numpy as np

from mcstn.training.validation import compare_with_best, validation_subset


def test_validation_subset_is_fixed_and_evenly_spread():
    assert validation_subset(5, None).tolist() == [0, 1, 2, 3, 4]
    assert validation_subset(5, 10).tolist() == [0, 1, 2, 3, 4]
    subset = validation_subset(100, 5)
    assert subset.dtype == np.int64 and subset.tolist() == [0, 25, 50, 74, 99]


def test_best_is_highest_success_else_lowest_loss():
    assert compare_with_best({"val_loss": 2.0}, None, "val_success") == (True, 2.0, "val_loss")
    assert compare_with_best({"val_loss": 3.0}, 2.0, "val_loss") == (False, 2.0, "val_loss")
    # a Success replaces a loss-selected best, and is never replaced by a loss
    assert compare_with_best({"val_success": 0.4}, 2.0, "val_loss") == (True, 0.4, "val_success")
    assert compare_with_best({"val_loss": 0.1}, 0.4, "val_success") == (False, 0.4, "val_success")
    assert compare_with_best({"val_success": 0.3}, 0.4, "val_success")[0] is False
    assert compare_with_best({"train_loss": 1.0}, None, "val_success") == (
        False,
        None,
        "val_success",
    )
