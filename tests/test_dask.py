"""Recipes on a real Dask cluster, and shard-at-a-time without one: the same bytes every way.

A ``LocalCluster`` of worker processes in-process, one ``dask scheduler`` / ``dask worker``
pair of subprocesses on 127.0.0.1, and a worker killed mid-run (Dask reruns its tasks). Every
cluster start and every wait is bounded in time.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from assetkit.api import merge_manifest
from assetkit.cli import app
from assetkit.cluster import dask_client, map_ordered
from assetkit.errors import BadArgument, BadManifest, ClusterError
from assetkit.recipes.params import RecipeParams
from assetkit.recipes.shards import write_recipes
from tests.dask_fixtures import kill_a_busy_worker

distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed (assetkit[dask])")

pytestmark = pytest.mark.dask
REPO = Path(__file__).resolve().parents[1]
PARAMS = RecipeParams(n=240, seed=11, shards=4, frames_per_identity=2)


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def reference(default_lib, tmp_path_factory) -> dict[str, bytes]:
    """The bytes of a run without Dask."""
    out = tmp_path_factory.mktemp("ref") / "rec"
    write_recipes(default_lib, PARAMS, out)
    return _files(out)


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=2) as c:
        yield c


def test_local_cluster_gives_the_same_bytes(default_lib, reference, client, tmp_path):
    result = write_recipes(default_lib, PARAMS, tmp_path / "rec", client=client)
    assert _files(tmp_path / "rec") == reference
    assert len(result.manifest["shards"]) == PARAMS.shards
    # the shards really ran on the workers, not in this process
    assert len(client.scheduler_info()["workers"]) == 2


def test_results_come_back_in_input_order_whatever_finishes_first(client):
    # later items finish first (shorter sleeps), results still follow the inputs
    items = [0.4, 0.3, 0.2, 0.1, 0.0]
    assert map_ordered(client, _sleep_then_return, items) == items
    assert map_ordered(None, _sleep_then_return, items) == items


def _sleep_then_return(x: float) -> float:
    time.sleep(x)
    return x


def _die(x: int) -> int:
    os._exit(3)  # the worker process dies mid-task, every time it runs


def test_a_task_whose_workers_keep_dying_is_a_named_cluster_error():
    import dask

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with pytest.raises(ClusterError, match=r"local cluster of 1 worker\(s\): a task's workers died 1 times"):
            with dask_client(workers=1) as c:
                map_ordered(c, _die, [1])
        # an error the task raises itself is not turned into a cluster error
        with pytest.raises(ZeroDivisionError):
            with dask_client(workers=1) as c:
                map_ordered(c, lambda x: 1 / x, [0])
        # and a cancelled task names the cluster too
        with pytest.raises(ClusterError, match="a task was cancelled"):
            with dask_client(workers=1) as c:
                fut = c.submit(_sleep_then_return, 5.0, pure=False)
                c.cancel([fut])
                fut.result()


def test_shards_written_one_at_a_time_merge_to_the_same_bytes(default_lib, reference, tmp_path):
    out = tmp_path / "rec"
    for k in (2, 0, 3, 1):  # any order, as a batch system's array job finishes them
        part = write_recipes(default_lib, PARAMS, out, shard_index=k)
        assert [s["file"] for s in part.manifest["shards"]] == [f"shard-0000{k}-of-00004.parquet"]
        assert not (out / "manifest.json").exists()
    merged = merge_manifest(out)
    assert _files(out) == reference  # the shard manifests are gone, manifest.json is a single run's
    assert merged.manifest == json.loads(reference["manifest.json"])


def test_merge_refuses_what_is_not_one_run(default_lib, tmp_path):
    out = tmp_path / "rec"
    with pytest.raises(BadManifest, match="no shard manifests"):
        merge_manifest(out)
    write_recipes(default_lib, PARAMS, out, shard_index=0)
    write_recipes(default_lib, PARAMS, out, shard_index=1)
    with pytest.raises(BadManifest, match=r"shards \[2, 3\] of 4 are not written yet"):
        merge_manifest(out)
    other = RecipeParams(n=240, seed=12, shards=4, frames_per_identity=2)
    write_recipes(default_lib, other, out, shard_index=2)
    with pytest.raises(BadManifest, match="disagrees with .* on parameters, seed"):
        merge_manifest(out)
    write_recipes(default_lib, PARAMS, out, shard_index=2)  # replaces shard 2's part
    write_recipes(default_lib, PARAMS, out, shard_index=3)
    (out / "shard-00003-of-00004.parquet").write_bytes(b"truncated")
    with pytest.raises(BadManifest, match="shard-00003-of-00004.parquet is missing or differs"):
        merge_manifest(out)
    write_recipes(default_lib, PARAMS, out, shard_index=3)
    assert len(merge_manifest(out).manifest["shards"]) == 4
    with pytest.raises(BadArgument, match=r"--shard-index must be in 0..3"):
        write_recipes(default_lib, PARAMS, out, shard_index=4)


def test_a_killed_worker_is_replaced_and_the_bytes_do_not_change(default_lib, reference, tmp_path):
    """SIGKILL one worker process while it writes a shard: Dask reruns its tasks elsewhere."""
    out = tmp_path / "rec"
    params = RecipeParams(n=240, seed=11, shards=4, frames_per_identity=2)
    with dask_client(workers=2) as c:
        with kill_a_busy_worker(c, poll=0.02) as killed:
            write_recipes(default_lib, params, out, client=c)
        assert killed, "no worker was seen busy, so none was killed"
        assert killed[0] not in c.run(os.getpid).values()  # the nanny started a new process
    assert _files(out) == reference


def test_scheduler_and_worker_subprocesses(default_lib, reference, asset_sources, asset_reference, tmp_path):
    """`dask scheduler` and `dask worker` as separate processes on 127.0.0.1; `assetkit sample
    --scheduler` sends them the shards, `assetkit ingest --scheduler` the clothing, hair and
    environment assets, `assetkit qa --scheduler` the hashing: the bytes of runs without Dask."""
    dask = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))
    if not Path(dask).exists():
        pytest.skip("the dask command-line tool is not installed")
    from assetkit.cluster import WORKER_ENV

    env = {**os.environ, **WORKER_ENV, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    sched_file = tmp_path / "scheduler.json"
    procs = [
        subprocess.Popen(
            [
                dask,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists():
            assert time.monotonic() < deadline and procs[0].poll() is None, "dask scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written whole, but give the writer a moment to close it
        address = json.loads(sched_file.read_text())["address"]
        procs.append(
            subprocess.Popen(
                [
                    dask,
                    "worker",
                    address,
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        with distributed.Client(address, timeout=60) as c:
            c.wait_for_workers(1, timeout=60)
        out = tmp_path / "rec"
        args = ["sample", "-L", str(default_lib.root), "--n", "240", "--seed", "11", "--shards", "4"]
        args += ["--frames-per-identity", "2", "--out", str(out), "--scheduler", address]
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 0, r.output
        assert _files(out) == reference

        from assetkit.library import Library

        lib = Library(tmp_path / "lib")
        args = ["ingest", *map(str, asset_sources), "-L", str(lib.root), "--scheduler", address, "--json"]
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 1, r.output  # the three bad inputs
        got = _ingest_result(lib, _report_from_json(r.stdout))
        assert (got["catalogs"], got["stored"]) == (asset_reference["catalogs"], asset_reference["stored"])

        reports = {}
        for name, extra in (("alone", []), ("spread", ["--scheduler", address])):
            js = tmp_path / f"qa-{name}.json"
            r = CliRunner().invoke(
                app, ["qa", "-L", str(lib.root), "--rules", "integrity", "--json-out", str(js), *extra]
            )
            assert r.exit_code in (0, 1), r.output
            reports[name] = json.loads(js.read_text())
        assert reports["spread"] == reports["alone"]
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_cli_cluster_options_and_merge(default_lib, reference, tmp_path):
    runner = CliRunner()
    base = ["sample", "-L", str(default_lib.root), "--n", "240", "--seed", "11", "--shards", "4"]
    base += ["--frames-per-identity", "2"]
    r = runner.invoke(app, [*base, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert r.exit_code == 2 and "give one" in r.stderr
    r = runner.invoke(app, [*base, "--workers", "0"])
    assert r.exit_code == 2 and "--workers must be at least 1" in r.stderr
    r = runner.invoke(app, [*base, "--shard-index", "9"])
    assert r.exit_code == 2 and "--shard-index must be in 0..3" in r.stderr
    out = tmp_path / "rec"
    for k in range(4):
        r = runner.invoke(app, [*base, "--out", str(out), "--shard-index", str(k)])
        assert r.exit_code == 0 and "merge-manifest" in r.stdout, r.output
    r = runner.invoke(app, ["merge-manifest", str(out), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["manifest"]["rows"] == 240
    assert _files(out) == reference
    r = runner.invoke(app, ["merge-manifest", str(tmp_path / "nothing")])
    assert r.exit_code == 2 and "no shard manifests" in r.stderr


def test_qa_hashes_on_the_cluster_give_the_same_report(default_lib, client, tmp_path):
    from assetkit.library import Library
    from assetkit.qa import run_qa
    from assetkit.qa.report_json import report_to_json

    lib = Library(tmp_path / "lib")
    shutil.copytree(default_lib.root, lib.root, ignore=shutil.ignore_patterns("sources"))
    rules = ["integrity", "clothing", "textures", "environments"]
    alone = run_qa(lib, rules, use_hash_cache=False)
    with distributed.get_task_stream(client) as stream:
        spread = run_qa(lib, rules, use_hash_cache=False, client=client)
    assert report_to_json(spread) == report_to_json(alone)
    # the re-checks (every texture set decoded, every environment texel measured) ran on the workers
    ran = {str(t["key"]).split("-")[0] for t in stream.data}
    assert {"_check_set", "_remeasure", "_hash_files"} <= ran, ran
    assert spread.hashed_files == alone.hashed_files > 50
    # a changed file is found the same way on the workers
    target = next(p for p in sorted((lib.root / "data" / "textures").rglob("*.png")))
    target.write_bytes(target.read_bytes()[:-1] + b"\0")
    changed = run_qa(lib, ["integrity.sha256"], use_hash_cache=False, client=client)
    assert [f.file for f in changed.findings if f.rule == "integrity.sha256"] == [
        target.relative_to(lib.root).as_posix()
    ]


def test_qa_check_cache_is_the_same_with_and_without_the_cluster(default_lib, client, tmp_path):
    """Content checks run on the workers fill the check cache with the same bytes as in-process
    ones, and a warm run sends no check to the workers: four reports, one JSON."""
    from assetkit.library import Library
    from assetkit.qa import run_qa
    from assetkit.qa.checkcache import cache_path
    from assetkit.qa.report_json import report_to_json

    lib = Library(tmp_path / "lib")
    shutil.copytree(default_lib.root, lib.root, ignore=shutil.ignore_patterns("sources"))
    shutil.rmtree(lib.root / "data" / "qa", ignore_errors=True)  # other tests' QA runs leave caches there
    rules = ["integrity.sha256", "textures", "environments", "poses.finite", "clothing"]
    spread_cold = run_qa(lib, rules, client=client)
    written_by_cluster = cache_path(lib).read_bytes()
    cache_path(lib).unlink()
    alone_cold = run_qa(lib, rules)
    assert cache_path(lib).read_bytes() == written_by_cluster
    with distributed.get_task_stream(client) as stream:
        spread_warm = run_qa(lib, rules, client=client)
    alone_warm = run_qa(lib, rules)
    assert {report_to_json(r) for r in (spread_cold, alone_cold, spread_warm, alone_warm)} == {
        report_to_json(alone_cold)
    }
    assert spread_warm.checked_items == alone_warm.checked_items == 0
    assert spread_warm.cached_checks == spread_cold.checked_items > 40
    ran = {str(t["key"]).split("-")[0] for t in stream.data}
    assert not {"_check_set", "_remeasure"} & ran, ran


def test_texture_ingest_on_the_cluster_writes_the_same_catalog(client, tmp_path):
    """Texture sets decoded and measured on the workers (a bad one rejected as without Dask):
    the same catalog layer, stats table and outcomes."""
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library
    from tests.texture_fixtures import make_root

    faces = {f"f{i}": ((150 + 9 * i, 110 + 5 * i, 90 + 4 * i), "female" if i % 2 else "male") for i in range(6)}
    bodies = {f"b{i}": ((148 + 9 * i, 108 + 5 * i, 88 + 4 * i), "female" if i % 2 else "male") for i in range(6)}
    root = make_root(tmp_path / "src", faces, bodies)
    (root / "face" / "bad_albedo.png").write_bytes(b"\x89PNG not an image")
    results = {}
    for name, c in (("alone", None), ("spread", client)):
        lib = Library(tmp_path / name)
        report = ingest(lib, [root], IngestOptions(workers=1, client=c))
        results[name] = (
            lib.catalog("textures").read_bytes(),
            sorted(p.relative_to(lib.root).as_posix() for p in (lib.root / "data").rglob("*") if p.is_file()),
            [(o.path, o.status, o.error, o.message) for o in report.outcomes],
        )
    assert results["spread"] == results["alone"]
    statuses = [o[1] for o in results["alone"][2]]
    assert statuses.count("rejected") == 1 and statuses.count("ingested") == 12


@pytest.mark.parametrize("fmt", ["parquet", "jsonl"])
def test_pose_table_chunks_on_the_cluster_give_the_same_bytes(default_lib, client, tmp_path, monkeypatch, fmt):
    """Chunks drawn on the workers (streams advanced to each chunk's first row) are the rows a
    single process draws: the same table bytes, chunk boundaries included."""
    import assetkit.poses.sample as ps

    monkeypatch.setattr(ps, "CHUNK_ROWS", 700)  # several chunks, the last one short
    params = ps.PoseSampleParams(n=2500, seed=4)
    ps.sample_poses(default_lib, params, tmp_path / f"alone.{fmt}")
    ps.sample_poses(default_lib, params, tmp_path / f"spread.{fmt}", client=client)
    assert (tmp_path / f"spread.{fmt}").read_bytes() == (tmp_path / f"alone.{fmt}").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [f"alone.{fmt}", f"spread.{fmt}"]
        + ([f"alone.{fmt}.meta.json", f"spread.{fmt}.meta.json"] if fmt == "jsonl" else [])
    )  # no staging folder left


# --- clothing, hair and environment ingest on the workers -----------------------------------
ASSET_DOMAINS = ("clothing", "hair", "environments")


@pytest.fixture(scope="module")
def asset_sources(default_lib, tmp_path_factory) -> list[Path]:
    """The default library's clothing, hair and environment sources, plus one bad input each
    (a garment whose asset.json is not JSON, a hair asset whose curves file is cut short, an
    .exr that is not an image)."""
    root = tmp_path_factory.mktemp("asset-src")
    for d in ASSET_DOMAINS:
        shutil.copytree(default_lib.root / "sources" / d, root / d)
    bad_garment = root / "clothing" / "top" / "zz_broken"
    shutil.copytree(root / "clothing" / "top" / "blouse", bad_garment)
    (bad_garment / "asset.json").write_text('{"name": "zz_broken", ')
    bad_hair = root / "hair" / "scalp" / "zz_cut"
    shutil.copytree(root / "hair" / "scalp" / "short_crop", bad_hair)
    sidecar = json.loads((bad_hair / "asset.json").read_text())
    (bad_hair / "asset.json").write_text(json.dumps({**sidecar, "name": "zz_cut"}))
    data = (bad_hair / "hair.usdc").read_bytes()
    (bad_hair / "hair.usdc").write_bytes(data[: len(data) // 3])
    (root / "environments" / "zz_noise.exr").write_bytes(b"v/1\x01" + bytes(range(256)) * 8)
    return [root / d for d in ASSET_DOMAINS]


def _report_from_json(text: str):
    from assetkit.ingest_types import IngestReport, Outcome

    return IngestReport([Outcome(**o) for o in json.loads(text)["outcomes"]])


def _ingest_result(lib, report) -> dict:
    """Catalog bytes, stored files (path -> sha256), outcomes: everything an ingest leaves."""
    stored = {
        p.relative_to(lib.root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted((lib.root / "data").rglob("*"))
        if p.is_file()
    }
    return {
        "catalogs": {d: lib.catalog(d).read_bytes() for d in ASSET_DOMAINS},
        "stored": stored,
        "outcomes": [(o.path, o.status, o.kind, o.asset_id, o.error, o.message) for o in report.outcomes],
    }


@pytest.fixture(scope="module")
def asset_reference(asset_sources, tmp_path_factory) -> dict:
    """What an ingest without Dask leaves."""
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library

    lib = Library(tmp_path_factory.mktemp("asset-ref") / "lib")
    return _ingest_result(lib, ingest(lib, asset_sources, IngestOptions(workers=1)))


def test_asset_ingest_on_the_cluster_writes_the_same_catalogs(asset_sources, asset_reference, client, tmp_path):
    """Clothing, hair and environments checked and stored on the workers (staged, then
    committed by this process): the same catalog bytes, stored files and outcomes as without
    Dask — the bad input of each domain rejected with the same message — and no staging area
    left. A second run finds every asset unchanged, on the workers too."""
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library

    lib = Library(tmp_path / "lib")
    report = ingest(lib, asset_sources, IngestOptions(workers=1, client=client))
    assert _ingest_result(lib, report) == asset_reference
    rejected = {o.asset_id: o.error for o in report.rejected}
    assert rejected == {"top/zz_broken": "BadSidecar", "scalp/zz_cut": "UnreadableFile", "zz_noise": "UnreadableFile"}
    assert report.counts["ingested"] == 28
    assert not [p for p in (lib.root / "data").iterdir() if p.name.startswith(".tmp-")]
    again = ingest(lib, asset_sources, IngestOptions(workers=1, client=client))
    assert again.counts == {"rejected": 3, "unchanged": 28}
    assert {d: lib.catalog(d).read_bytes() for d in ASSET_DOMAINS} == asset_reference["catalogs"]


def test_a_staging_area_left_by_a_killed_ingest_is_swept(asset_sources, tmp_path):
    """A committer killed before it renamed a staged folder leaves data/.tmp-staging-*; the
    next ingest (under the lock) removes it, and nothing in it was ever in a catalog."""
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library
    from assetkit.staging import STAGING_PREFIX

    lib = Library(tmp_path / "lib")
    left = lib.root / "data" / f"{STAGING_PREFIX}killed" / "data" / "hair" / "scalp" / "x" / "0123456789ab"
    left.mkdir(parents=True)
    (left / "payload.usdc").write_bytes(b"half")
    ingest(lib, [asset_sources[1]], IngestOptions(workers=1))
    assert not (lib.root / "data" / f"{STAGING_PREFIX}killed").exists()


def test_a_killed_worker_during_ingest_changes_no_byte(asset_sources, asset_reference, tmp_path):
    """SIGKILL a worker while it checks and stages assets: Dask reruns its tasks on the
    other (or on the nanny's new process), and the catalogs are the bytes of a run without Dask."""
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library

    lib = Library(tmp_path / "lib")
    with dask_client(workers=2) as c:
        with kill_a_busy_worker(c) as killed:
            report = ingest(lib, asset_sources, IngestOptions(workers=1, client=c))
        assert killed, "no worker was seen busy, so none was killed"
        assert killed[0] not in c.run(os.getpid).values()  # the nanny started a new process
    assert _ingest_result(lib, report) == asset_reference


def test_a_killed_worker_during_qa_hashing_changes_no_finding(default_lib, tmp_path, monkeypatch):
    """QA's hashing with a worker killed mid-run: the same report as without Dask."""
    import assetkit.qa.hashcache as hc
    from assetkit.library import Library
    from assetkit.qa import run_qa
    from assetkit.qa.report_json import report_to_json

    monkeypatch.setattr(hc, "BATCH_FILES", 3)  # many small tasks, so one is running when the killer looks
    lib = Library(tmp_path / "lib")
    shutil.copytree(default_lib.root, lib.root, ignore=shutil.ignore_patterns("sources"))
    alone = run_qa(lib, ["integrity"], use_hash_cache=False)
    with dask_client(workers=2) as c:
        with kill_a_busy_worker(c) as killed:
            spread = run_qa(lib, ["integrity"], use_hash_cache=False, client=c)
        assert killed, "no worker was seen busy, so none was killed"
    assert report_to_json(spread) == report_to_json(alone)
    assert spread.hashed_files == alone.hashed_files > 50
