"""Pose ingest on a real Dask cluster (issue 16.2): the workers read, hash, check and resample,
and stage the frames in the library; this process alone commits. The same bytes and outcomes
as the threads, for any worker count and completion order; a killed worker's files are read
again; a committer killed mid-run commits nothing and leaves nothing the next ingest trips on.
Every cluster start and every wait is bounded in time.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from assetkit.cluster import dask_client
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.poses import paths
from assetkit.staging import STAGING_PREFIX
from tests.conftest import make_tree, smplh_npz
from tests.dask_fixtures import kill_a_busy_worker
from tests.ingest_fixtures import mixed_pose_tree

distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed (assetkit[dask])")

pytestmark = pytest.mark.dask
REPO = Path(__file__).resolve().parents[1]


def _library_bytes(lib: Library) -> dict[str, bytes]:
    # everything but the lock and the stats cache (stats of the same files are the same, but
    # a fixture written just now has racy stats that no run records: compare what is content)
    return {
        p.relative_to(lib.root).as_posix(): p.read_bytes()
        for p in sorted(lib.root.rglob("*"))
        if p.is_file() and p.name not in (".assetkit.lock", "source-stats.json")
    }


def _staged(lib: Library) -> list[Path]:
    """Everything in the library's staging areas (``data/.tmp-staging-*``, assetkit.staging)."""
    return [p for area in lib.path("data").glob(STAGING_PREFIX + "*") for p in area.rglob("*")] + list(
        lib.path("data").glob(STAGING_PREFIX + "*")
    )


def _outcomes(report) -> list[tuple]:
    return [(o.path, o.status, o.error, o.message, o.frames) for o in report.outcomes]


@pytest.fixture(scope="module")
def tree(tmp_path_factory) -> Path:
    root = mixed_pose_tree(tmp_path_factory.mktemp("poses") / "src")
    # more and longer takes, so that tasks finish out of order on two workers
    make_tree(
        root, {f"Big/S{i}/long{i}_poses.npz": smplh_npz(frames=400 + 300 * (i % 3), seed=20 + i) for i in range(6)}
    )
    return root


@pytest.fixture(scope="module")
def reference(tree, tmp_path_factory):
    lib = Library(tmp_path_factory.mktemp("ref") / "lib")
    report = ingest(lib, [tree], IngestOptions(workers=2))
    assert report.counts == {"ingested": 17, "recognised": 1, "rejected": 2}
    return _library_bytes(lib), _outcomes(report)


@pytest.mark.parametrize("workers", [1, 2])
def test_workers_write_the_same_bytes_as_the_threads(tree, reference, tmp_path, workers):
    lib = Library(tmp_path / "lib")
    with dask_client(workers=workers) as client:
        with distributed.get_task_stream(client) as stream:
            report = ingest(lib, [tree], IngestOptions(workers=1, client=client))
    assert (_library_bytes(lib), _outcomes(report)) == reference
    # the files were read on the workers (runs of consecutive files, at least one per worker
    # and more when there are enough files), not in this process
    tasks = [t for t in stream.data if t["key"].startswith("prepare_pose_files")]
    assert 2 <= len(tasks) <= 20
    assert len({t["worker"] for t in tasks}) == workers
    assert not _staged(lib)  # staged frames appended, the staging area removed


def test_reingest_on_the_cluster_reads_only_what_changed(tree, tmp_path):
    lib = Library(tmp_path / "lib")
    with dask_client(workers=2) as client:
        first = ingest(lib, [tree], IngestOptions(client=client))
        again = ingest(lib, [tree], IngestOptions(client=client))
    assert first.counts["ingested"] == 17
    assert again.counts == {"unchanged": 17, "recognised": 1, "rejected": 2}  # bad files are still named


def test_a_killed_worker_is_replaced_and_the_bytes_do_not_change(tree, reference, tmp_path):
    """SIGKILL one worker process while it reads a file: Dask reruns its tasks on the others,
    and the staged file it may have half-written is rewritten whole."""
    lib = Library(tmp_path / "lib")
    with dask_client(workers=2) as c:
        with kill_a_busy_worker(c) as killed:
            report = ingest(lib, [tree], IngestOptions(client=c))
        assert killed, "no worker was seen busy, so none was killed"
        assert killed[0] not in c.run(os.getpid).values()  # the nanny started a new process
    assert (_library_bytes(lib), _outcomes(report)) == reference


DRIVER = r"""
import os, sys, time
marker = sys.argv[1]
from assetkit.poses import ingest as pose_ingest
real = pose_ingest._store_motion
calls = [0]

def store_motion(*a, **k):
    r = real(*a, **k)
    calls[0] += 1
    if calls[0] == 5:  # frames of five files appended, more staged, nothing committed yet
        with open(marker + ".tmp", "w") as fh:
            fh.write(str(os.getpid()))
        os.replace(marker + ".tmp", marker)
        time.sleep(120)
    return r

pose_ingest._store_motion = store_motion
from assetkit.cli import main
sys.argv = ["assetkit", "ingest", *sys.argv[2:]]
main()
"""


def test_a_committer_killed_mid_run_commits_nothing(tree, reference, tmp_path):
    lib = Library(tmp_path / "lib")
    marker = tmp_path / "paused"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen(
        [sys.executable, "-c", DRIVER, str(marker), str(tree), "--library", str(lib.root), "--workers", "2"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its own process group: the cluster's processes go with it
    )
    try:
        deadline = time.monotonic() + 180
        while not marker.exists():
            assert proc.poll() is None and time.monotonic() < deadline, "the ingest did not reach the pause"
            time.sleep(0.05)
        while not any(p.suffix == ".frames" for p in _staged(lib)):  # the workers stage ahead of the committer
            assert time.monotonic() < deadline, (
                f"no staged frames appeared in the library: {sorted(lib.root.rglob('*'))}"
            )
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the committer and the workers it started
        proc.wait(30)
    # no partial commit: the catalog is the empty one the library started with, no segment
    assert not list(lib.path(paths.STORE).glob("seg-*"))
    assert "sequenceId" not in lib.catalog("poses").read_text()
    report = ingest(lib, [tree], IngestOptions(workers=2))  # the next ingest sweeps the leftovers
    assert not _staged(lib)
    assert (_library_bytes(lib), _outcomes(report)) == reference
