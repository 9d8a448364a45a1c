"""``assetkit info`` section for poses: sequences, frames, hours, per-dataset and hand coverage."""

from __future__ import annotations

from collections import defaultdict

from ..library import Library
from .catalog import read_catalog


def summarise(library: Library) -> dict:
    """Counts of the pose catalog; ``hours`` at the stored frame rate, ``stored_fps`` a number
    when every sequence shares one rate, else the sorted list of rates."""
    cat = read_catalog(library)
    seqs = cat.sorted_sequences()
    datasets: dict[str, dict] = defaultdict(
        lambda: {"sequences": 0, "frames": 0, "hours": 0.0, "hands_captured_sequences": 0}
    )
    frames = 0
    hand_frames = 0
    fps = sorted({e.stored_fps for e in seqs})
    for e in seqs:
        d = datasets[e.dataset]
        d["sequences"] += 1
        d["frames"] += e.frame_count
        d["hours"] += e.frame_count / e.stored_fps / 3600.0
        d["hands_captured_sequences"] += int(e.hands_captured)
        frames += e.frame_count
        hand_frames += e.frame_count if e.hands_captured else 0
    return {
        "sequences": len(seqs),
        "frames": frames,
        "hours": sum(e.frame_count / e.stored_fps for e in seqs) / 3600.0,
        "stored_fps": fps[0] if len(fps) == 1 else fps,
        "hands_captured_sequences": sum(e.hands_captured for e in seqs),
        "hands_captured_frame_share": hand_frames / frames if frames else 0.0,
        "datasets": dict(sorted(datasets.items())),
        "hand_libraries": len(cat.sorted_libraries("hands")),
        "expression_libraries": len(cat.sorted_libraries("expressions")),
    }
