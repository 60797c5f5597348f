"""The tracker's output, bit for bit, against a committed record of it.

The SAD is an integer sum and the points are a handful of IEEE double operations in a fixed
order, so they are the same numbers on every machine: any change to the tracker that moves a
point by one bit (a reordered sum, numpy arithmetic swapped for Python's or C's) fails here,
where the closed-loop tests, comparing a run with itself, cannot see it. 40 synthetic frames
(96 x 128, four drifting discs with grey-level noise, one disc jumping away for seven frames)
through :func:`~avs_cli.core.recovery.track_checked` with the consistency check and the
re-acquisition on, by the compiled paths and by the numpy and Python ones. An intended change regenerates the record::

    python tests/core/test_tracker_golden.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from avs_cli.core import recovery as rec
from avs_cli.core import tracker as trk

GOLDEN = Path(__file__).with_name("golden") / "tracker_points.json"
CENTRES = [(30, 25), (95, 22), (98, 70), (28, 72)]


def frames() -> list[np.ndarray]:
    rng = np.random.default_rng(20261215)
    base = rng.integers(60, 200, size=(96, 128)).astype(np.int16)
    yy, xx = np.mgrid[:96, :128]
    images = []
    for k in range(40):
        img = base.copy()
        for i, (cx, cy) in enumerate(CENTRES):
            # sub-pixel drift; disc 2 jumps 9 px away at k = 25 and back at k = 32
            dx, dy = 0.37 * k + (9.0 if (i == 2 and 25 <= k < 32) else 0.0), -0.21 * k
            img[(xx - cx - dx) ** 2 + (yy - cy - dy) ** 2 < 36] = 20
        img += rng.integers(-6, 7, size=img.shape).astype(np.int16)
        images.append(np.clip(img, 0, 255).astype(np.uint8))
    return images


def record() -> list[dict]:
    tconfig = trk.TrackerConfig(template_px=11, search_px=6, min_marker_area_px=4)
    rconfig = rec.RecoveryConfig(consistency_px=3.0, reacquire_search_px=10)
    images = frames()
    state = rec.with_wide_tiles(trk.register(images[0], trk.detect_markers(images[0], tconfig), tconfig), rconfig)
    rows = []
    for image in images:
        state, points, scores, lost, status = rec.track_checked(state, image, tconfig, rconfig)
        rows.append({"points": [float(v).hex() for v in points.ravel()],
                     "scores": [float(v).hex() for v in scores], "lost": lost.tolist(), "status": status.tolist()})
    return rows


#: the compiled paths (the search, its refinement and the quick loss check in C) where built, and
#: the numpy search with the Python check, which must give the same bits
PATHS = ("compiled", "python") if trk._sad is not None and rec._consistency is not None else ("python",)


@pytest.mark.parametrize("path", PATHS)
def test_the_tracker_gives_the_recorded_points_bit_for_bit(path, monkeypatch):
    if path == "python":
        monkeypatch.setattr(trk, "_sad", None)
        monkeypatch.setattr(rec, "_consistency", None)
    expected = json.loads(GOLDEN.read_text())
    got = record()
    assert len(got) == len(expected)
    for k, (row, want) in enumerate(zip(got, expected)):
        assert row == want, f"frame {k}: {row} != {want}"
    # the record exercises what it claims to: a jump lost, then lost by score, then held again
    disc_2 = [row["status"][2] for row in expected]
    assert disc_2[25] == rec.TRACK_LOST_JUMP and rec.TRACK_LOST_SCORE in disc_2[26:32] and disc_2[-1] == rec.TRACK_HELD


if __name__ == "__main__":
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(record(), separators=(",", ":")) + "\n")
    sys.exit(0)
