"""Fuzz: valid npz, pickle, PNG, JSON, OBJ, PLY and USD files with random byte mutations
(flips, overwrites, truncations, insertions, absurd numbers), ingested with good files of
every kind in the same run, by the real CLI in a subprocess.

Asserted per run: exit 0 or 1 (never a traceback, never exit 2 for bad inputs), it ends
within the timeout (no hang), peak resident memory of the process (``ru_maxrss`` from
``wait4``) stays under 2 GB with ``RLIMIT_AS`` as a backstop, and every good file is ingested.

The default run is one random example plus the fixed hostile set (each is one CLI process,
~5 s, mostly imports); set ``ASSETKIT_FUZZ_EXAMPLES=200`` for a campaign (50 examples passed
when this was written).
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.clothing_fixtures import accessory_sidecar, box, obj_text, write_usd_mesh
from tests.conftest import smplh_npz
from tests.image_fixtures import write_image
from tests.pose_fixtures import mosh_legacy, npz_bytes, py2_pickle
from tests.texture_fixtures import skin8

REPO = Path(__file__).resolve().parents[1]
PEAK_RSS_LIMIT = 2 << 30
ADDRESS_SPACE_LIMIT = 6 << 30  # backstop only: the imports (pxr, OIIO, pymeshlab) map ~1-2 GB
TIMEOUT_S = 240
KINDS = ("npz", "pickle", "png", "json", "obj", "ply", "usd")


def _ply_text(points: np.ndarray, faces: np.ndarray) -> bytes:
    head = (
        f"ply\nformat ascii 1.0\nelement vertex {len(points)}\nproperty float x\nproperty float y\n"
        f"property float z\nelement face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    body = "".join(f"{x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in points)
    body += "".join("3 " + " ".join(map(str, f)) + "\n" for f in faces)
    return (head + body).encode()


def seeds(tmp: Path) -> dict[str, bytes]:
    """One valid file of each kind (the real layouts the domains read)."""
    pts, faces = box()
    write_image(tmp / "seed.png", skin8((200, 150, 120), 32))
    write_usd_mesh(tmp / "seed.usda", pts, [3] * len(faces), faces.reshape(-1).tolist())
    return {
        "npz": npz_bytes(smplh_npz(40, seed=11)),
        "pickle": py2_pickle(mosh_legacy(30)),
        "png": (tmp / "seed.png").read_bytes(),
        "json": json.dumps({"gender": "female", "source": "scan", "licence": "CC0"}).encode(),
        "obj": obj_text(pts, faces).encode(),
        "ply": _ply_text(pts, faces),
        "usd": (tmp / "seed.usda").read_bytes(),
    }


# --- mutations ---------------------------------------------------------------------------
ABSURD = [b"1e308", b"-1e300", b"nan", b"inf", b"99999999999999999999", b"4000000000", b"0", b"-1", b"[[[["]

op = st.one_of(
    st.tuples(st.just("flip"), st.floats(0, 1), st.integers(1, 255)),
    st.tuples(st.just("write"), st.floats(0, 1), st.binary(min_size=1, max_size=16)),
    st.tuples(st.just("truncate"), st.floats(0, 1), st.just(b"")),
    st.tuples(st.just("insert"), st.floats(0, 1), st.binary(min_size=1, max_size=64)),
    st.tuples(st.just("number"), st.floats(0, 1), st.sampled_from(ABSURD)),
    st.tuples(st.just("repeat"), st.floats(0, 1), st.integers(2, 200).map(lambda n: n.to_bytes(2, "little"))),
)


def mutate(data: bytes, ops: list[tuple]) -> bytes:
    buf = bytearray(data)
    for kind, where, arg in ops:
        i = min(len(buf) - 1, int(where * len(buf))) if buf else 0
        if not buf:
            buf += b"\0"
        if kind == "flip":
            buf[i] ^= arg
        elif kind == "write":
            buf[i : i + len(arg)] = arg
        elif kind == "truncate":
            del buf[i:]
        elif kind == "insert":
            buf[i:i] = arg
        elif kind == "number":  # overwrite the next digit run with an absurd number
            j = next((k for k in range(i, len(buf)) if chr(buf[k]).isdigit()), None)
            if j is not None:
                k = j
                while k < len(buf) and (chr(buf[k]).isdigit() or buf[k] in b".e-"):
                    k += 1
                buf[j:k] = arg
        elif kind == "repeat":  # a slice repeated (a larger claimed structure)
            n = int.from_bytes(arg, "little")
            buf[i:i] = bytes(buf[i : i + 16]) * n
    return bytes(buf[: 9 << 20])  # inputs stay under 10 MB


def build_sources(root: Path, seed: dict[str, bytes], mutants: dict[str, bytes]) -> dict[str, Path]:
    """Good files of every kind plus the mutants, in each domain's layout. Returns the good files."""
    poses = root / "poses" / "DS" / "S1"
    tex = root / "tex" / "face"
    clothing = root / "clothing" / "headwear"
    good: dict[str, Path] = {}

    def put(path: Path, data: bytes) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        return path

    good["npz"] = put(poses / "good_poses.npz", seed["npz"])
    good["pickle"] = put(poses / "good.pkl", seed["pickle"])
    good["png"] = put(tex / "good_albedo.png", seed["png"])
    good["json"] = put(tex / "good.json", seed["json"])
    for kind, name in (("obj", "mesh.obj"), ("ply", "mesh.ply"), ("usd", "mesh.usda")):
        folder = clothing / f"good{kind}"
        good[kind] = put(folder / name, seed[kind])
        put(folder / "asset.json", json.dumps(accessory_sidecar("headwear", f"good{kind}")).encode())
    put(poses / "mut_poses.npz", mutants["npz"])
    put(poses / "mut.pkl", mutants["pickle"])
    put(tex / "mut_albedo.png", mutants["png"])
    put(tex / "mutj_albedo.png", seed["png"])
    put(tex / "mutj.json", mutants["json"])
    for kind, name in (("obj", "mesh.obj"), ("ply", "mesh.ply"), ("usd", "mesh.usda")):
        folder = clothing / f"mut{kind}"
        put(folder / name, mutants[kind])
        put(folder / "asset.json", json.dumps(accessory_sidecar("headwear", f"mut{kind}")).encode())
    mj = clothing / "mutjson"
    put(mj / "mesh.obj", seed["obj"])
    put(mj / "asset.json", mutate(json.dumps(accessory_sidecar("headwear", "mutjson")).encode(), [("flip", 0.5, 7)]))
    return good


def _limit_address_space() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_LIMIT, ADDRESS_SPACE_LIMIT))


def run_ingest(lib: Path, sources: list[Path]) -> tuple[int, str, str, int, float]:
    """The CLI in a subprocess: ``(exit code, stdout, stderr, peak RSS bytes, seconds)``."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable,
        "-c",
        "import sys; from assetkit.cli import main; sys.argv[0] = 'assetkit'; main()",
        "ingest",
        "--library",
        str(lib),
        "--json",
        *map(str, sources),
    ]
    t0 = time.monotonic()
    out_path, err_path = lib.parent / "stdout.txt", lib.parent / "stderr.txt"
    with open(out_path, "wb") as out, open(err_path, "wb") as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=env, preexec_fn=_limit_address_space, cwd=lib.parent)
        deadline = t0 + TIMEOUT_S
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() > deadline:
                proc.kill()
                os.wait4(proc.pid, 0)
                pytest.fail(f"ingest did not finish within {TIMEOUT_S} s (a hang on a mutated input?)")
            time.sleep(0.05)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return (
        proc.returncode,
        out_path.read_text(errors="replace"),
        err_path.read_text(errors="replace"),
        usage.ru_maxrss * 1024,
        time.monotonic() - t0,
    )


def _examples() -> int:
    return int(os.environ.get("ASSETKIT_FUZZ_EXAMPLES", "1"))


def check_run(tmp: Path, mutants: dict[str, bytes], seed: dict[str, bytes]) -> None:
    src = tmp / "src"
    good = build_sources(src, seed, mutants)
    lib = tmp / "lib"
    code, out, err, rss, _ = run_ingest(lib, [src / "poses", src / "tex", src / "clothing"])
    assert "Traceback" not in err and "Traceback" not in out, err[-3000:]
    assert code in (0, 1), (code, err[-3000:])
    assert rss < PEAK_RSS_LIMIT, f"peak RSS {rss / 2**30:.2f} GB"
    report = json.loads(out)
    by_path = {o["path"]: o for o in report["outcomes"]}
    by_id = {o["asset_id"]: o for o in report["outcomes"] if o["asset_id"]}
    for kind, path in good.items():
        if kind in ("npz", "pickle"):
            o = by_path[str(path)]
        elif kind in ("png", "json"):
            o = by_id["face/good"]
        else:
            o = by_path[str(path.parent)]
        assert o["status"] == "ingested", (kind, o)


ops_per_kind = st.fixed_dictionaries({k: st.lists(op, min_size=1, max_size=4) for k in KINDS})


@settings(
    max_examples=_examples(),
    deadline=None,
    derandomize="ASSETKIT_FUZZ_EXAMPLES" not in os.environ,  # the suite's run is reproducible; campaigns explore
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(ops=ops_per_kind)
def test_mutated_inputs_never_crash_hang_or_blow_up(ops, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    seed = seeds(tmp)
    check_run(tmp, {k: mutate(seed[k], ops[k]) for k in KINDS}, seed)


def test_known_hostile_inputs_in_one_run(tmp_path):
    """The campaign's worst finds, fixed bytes: a zip bomb member header, a pickle array
    from a shape, a PLY claiming 2e8 vertices, a 10^5-deep JSON, USD `float[] points`."""
    seed = seeds(tmp_path)
    import io
    import zipfile

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**9, 156)})
    bomb = io.BytesIO()
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("poses.npy", header.getvalue() + bytes(4096))
    mutants = {
        "npz": bomb.getvalue(),
        "pickle": b"(dp0\nVfullpose\np1\ncnumpy\nndarray\n((I1000000\nI165\nttRs.",
        "png": seed["png"][:200],
        "json": b"[" * 100_000 + b"]" * 100_000,
        "obj": b"v 1e308 1e308 1e308\n" * 3 + b"f 1 2 3\n",
        "ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 200000000\nproperty float x\nproperty float y\n"
        b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" + bytes(40),
        "usd": b'#usda 1.0\ndef Mesh "M"\n{\n    float[] points = [0, 0, 0, 1, 0, 0, 0, 1]\n'
        b"    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n}\n",
    }
    check_run(tmp_path, mutants, seed)
