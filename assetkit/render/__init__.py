"""``assetkit render``: scenes (or recipe rows, made into scenes first) rendered by Blender's Cycles.

Needs the ``render`` extra (``bpy``, Blender as a Python module). bpy is never imported here:
the Blender work runs in a child process (:mod:`assetkit.render.blender`), one per call, which
imports each scene with Blender's USD importer and renders it on the CPU. What Blender takes from
the scene and what the child sets itself is listed in docs/rendering.md.

Outputs per scene ``<stem>``: ``<stem>.png`` (8-bit sRGB, the Standard view transform) and, with
passes, ``<stem>.exr`` (multi-part OpenEXR, 32-bit float: ``ViewLayer.Combined`` RGBA linear,
``ViewLayer.Depth.Z`` camera distance in metres, ``ViewLayer.Object Index.X`` the segmentation id
of :mod:`assetkit.scene.build` — 0 background and ground, 1 the body, 2.. accessories) and
``<stem>.segmentation.json`` mapping ids to prim paths. :func:`read_exr_passes` reads the EXR.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import AssetkitError, BadArgument
from ..progress import NULL_PROGRESS, ProgressSink
from .blender import RESULT_PREFIX

PASSES = ("depth", "segmentation")
DEVICES = ("CPU",)
SCENE_SUFFIXES = (".usd", ".usda", ".usdc")


class RenderUnavailable(AssetkitError):
    """bpy (the ``render`` extra) is not installed."""


@dataclass
class RenderResult:
    scene: str
    png: str | None
    exr: str | None
    seconds: float
    error: str | None = None

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def bpy_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("bpy") is not None


def scene_job(scene: Path, out_dir: Path, exr: bool) -> dict:
    """What the Blender child needs of one scene, read with usd-core: image size, shadow catchers, ids."""
    from pxr import Usd, UsdRender

    stage = Usd.Stage.Open(str(scene))
    if stage is None or not stage.GetDefaultPrim():
        raise BadArgument("not an assetkit scene (no default prim)", path=scene)
    width = height = 256
    catchers, segmentation = [], {}
    for prim in stage.Traverse():
        if prim.IsA(UsdRender.Settings):
            res = UsdRender.Settings(prim).GetResolutionAttr().Get()
            if res is not None:
                width, height = int(res[0]), int(res[1])
        if prim.GetAttribute("assetkit:shadowCatcher").Get():
            catchers.append(prim.GetName())
        seg = prim.GetAttribute("assetkit:segmentationId").Get()
        if seg is not None:
            segmentation[prim.GetName()] = (int(seg), str(prim.GetPath()))
    stem = scene.stem
    return {
        "scene": str(scene.resolve()),
        "png": str((out_dir / f"{stem}.png").resolve()),
        "exr": str((out_dir / f"{stem}.exr").resolve()) if exr else None,
        "width": width,
        "height": height,
        "shadow_catchers": catchers,
        "segmentation": {name: sid for name, (sid, _) in segmentation.items()},
        "_paths": {str(sid): path for sid, path in segmentation.values()},
    }


def render_scenes(
    scenes: list[Path],
    out_dir: str | Path,
    *,
    samples: int = 16,
    device: str = "CPU",
    passes: tuple[str, ...] = (),
    threads: int | None = None,
    progress: ProgressSink = NULL_PROGRESS,
) -> list[RenderResult]:
    """Render each scene file to ``out_dir``; a scene that fails is reported in its result, not raised."""
    if not isinstance(samples, int) or samples < 1:
        raise BadArgument(f"--samples must be a positive integer, got {samples!r}")
    if device.upper() not in DEVICES:
        raise BadArgument(f"--device {device!r}: this renderer runs Cycles on {', '.join(DEVICES)}")
    unknown = [p for p in passes if p not in PASSES]
    if unknown:
        raise BadArgument(f"unknown pass(es) {', '.join(unknown)}; expected {', '.join(PASSES)}")
    if not bpy_available():
        raise RenderUnavailable(
            "rendering needs Blender as a Python module: pip install 'assetkit[render]' (bpy 5.0.1, Python 3.11)"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [scene_job(Path(s), out, bool(passes)) for s in scenes]
    for job in jobs:
        if job["exr"]:
            Path(job["exr"]).with_suffix(".segmentation.json").write_text(
                json.dumps({"0": "background", **job["_paths"]}, indent=1, sort_keys=True) + "\n"
            )
    spec = {"samples": samples, "device": device.upper(), "threads": threads, "jobs": jobs}
    results: dict[str, RenderResult] = {}
    with (
        tempfile.TemporaryDirectory(prefix="assetkit-render-") as tmp,
        progress.task("images", total=len(jobs), unit="image") as task,
    ):
        job_file = Path(tmp) / "job.json"
        job_file.write_text(json.dumps(spec))
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])  # assetkit's parent: the child imports it the same way
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        proc = subprocess.Popen(
            [sys.executable, "-m", "assetkit.render.blender", str(job_file)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            cwd=tmp,
        )
        assert proc.stdout is not None
        for line in proc.stdout:  # Blender's own log lines are interleaved; ours are prefixed
            if not line.startswith(RESULT_PREFIX):
                continue
            r = json.loads(line[len(RESULT_PREFIX) :])
            results[r["scene"]] = RenderResult(
                r["scene"], r.get("png"), r.get("exr"), float(r.get("seconds", 0.0)), r.get("error")
            )
            task.advance(1)
        stderr = proc.stderr.read() if proc.stderr else ""
        proc.wait()
    out_list = []
    for job in jobs:
        r = results.get(job["scene"])
        if r is None:
            tail = "; ".join(stderr.strip().splitlines()[-3:])
            r = RenderResult(
                job["scene"], None, None, 0.0, f"Blender exited ({proc.returncode}) before this scene: {tail}"
            )
        out_list.append(r)
    return out_list


def read_exr_passes(path: str | Path) -> dict[str, np.ndarray]:
    """A rendered EXR's passes: ``combined`` (H,W,4) linear, ``depth`` (H,W) m, ``segmentation`` (H,W) int32."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise AssetkitError(f"cannot read the EXR ({oiio.geterror().strip()})", path=path)
    out: dict[str, np.ndarray] = {}
    try:
        k = 0
        while inp.seek_subimage(k, 0):
            spec = inp.spec()
            px = np.asarray(inp.read_image(k, 0, 0, spec.nchannels, oiio.FLOAT)).reshape(spec.height, spec.width, -1)
            names = list(spec.channelnames)
            for i, name in enumerate(names):
                if ".Combined." in name and "combined" not in out:
                    out["combined"] = px[..., [names.index(n) for n in names if ".Combined." in n]]
                elif name.endswith("Depth.Z"):
                    out["depth"] = px[..., i]
                elif "Object Index" in name or name.endswith("IndexOB.X"):
                    out["segmentation"] = np.rint(px[..., i]).astype(np.int32)
            k += 1
    finally:
        inp.close()
    return out
