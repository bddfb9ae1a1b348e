"""The temp words at the edges of their dead band: a change of centre distance within
+-TEMPORAL_THRESHOLD, edges included, "does not change"."""

from __future__ import annotations

import pytest

from llara_data.text.relations import TEMPORAL_THRESHOLD, temporal


def _box(cx: float, cy: float = 0.5, w: float = 0.1, h: float = 0.1) -> dict[str, float]:
    return {"cx": cx, "cy": cy, "w": w, "h": h}


@pytest.mark.parametrize(
    ("change", "word"),
    [
        (TEMPORAL_THRESHOLD, "same"),  # the band's upper edge is inside it
        (-TEMPORAL_THRESHOLD, "same"),  # and so is its lower edge
        (0.0, "same"),
        (TEMPORAL_THRESHOLD * 1.5, "far"),
        (-TEMPORAL_THRESHOLD * 1.5, "closer"),
    ],
)
def test_a_distance_change_on_the_dead_band_edge_does_not_change(change: float, word: str) -> None:
    # the reference at 0 and the ego on it, then (or before) `change` away: the change of the
    # centre distance is exactly `change`, with no rounding in between
    ref, on = _box(0.0), _box(0.0)
    away = _box(abs(change))
    before, after = (on, away) if change >= 0 else (away, on)
    result = temporal(ref, before, ref, after)
    assert result.ddistance == change and result.change == word

