"""The early stop: on a flat loss after 2 x patience steps, never while it falls, never at patience 0."""
from dmvsnet.adaptation.plateau import Plateau


def _stops_at(losses, patience, min_delta=0.01):
    plateau = Plateau(patience, min_delta)
    for i, loss in enumerate(losses):
        if plateau.update(loss):
            return i + 1
    return None


def test_a_flat_loss_stops_once_two_windows_are_seen():
    assert _stops_at([1.0] * 10, patience=3) == 6


def test_a_falling_loss_does_not_stop_and_noise_is_averaged():
    falling = [1.0 * 0.95 ** i for i in range(20)]
    assert _stops_at(falling, patience=3) is None
    # every other step a harder view: single steps jump by 30 %, the windows' means fall steadily
    noisy = [v * (1.3 if i % 2 else 1.0) for i, v in enumerate(falling)]
    assert _stops_at(noisy, patience=4) is None
    # then flat: the last falling step already equals the flat ones, so 7 flat steps make two flat windows
    assert _stops_at(falling + [falling[-1]] * 8, patience=4) == 27


def test_patience_zero_never_stops_and_min_delta_sets_what_counts_as_falling():
    assert _stops_at([1.0] * 10, patience=0) is None
    slow = [1.0 * 0.99 ** i for i in range(30)]  # 1 % a step: 3 % between windows of 3
    assert _stops_at(slow, patience=3, min_delta=0.01) is None
    assert _stops_at(slow, patience=3, min_delta=0.05) == 6
