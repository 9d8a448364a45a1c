"""The Blender side of ``assetkit render``: run as ``python -m assetkit.render.blender JOB.json``.

It runs in its own process (see :mod:`assetkit.render`): bpy is a whole Blender with its own USD
libraries, which should not share a process with usd-core's, and a Blender crash must not take
the caller down. The job is JSON: ``{"samples", "device", "threads", "jobs": [{"scene", "png",
"exr" (or null), "width", "height", "shadow_catchers": [prim names], "segmentation": {prim name:
id}}]}``; one JSON line per finished image goes to stdout, prefixed ``ASSETKIT_RESULT``.

Per scene, exactly the steps USD cannot carry into Blender (docs/rendering.md):

1. ``read_factory_settings(use_empty=True)``, then a World, since the USD importer turns the
   DomeLight into world lighting only into an existing World (``create_world_material``);
2. the USD import itself (``import_all_materials``: UsdPreviewSurface -> Principled BSDF);
3. the scene camera, image size, Cycles on the device with the sample count, a fixed seed,
   the Standard view transform (no tone curve: pixel values are the renderer's, sRGB-encoded);
4. the ground's ``is_shadow_catcher`` (USD has no shadow-catcher concept);
5. ``pass_index`` per object from ``assetkit:segmentationId`` and the depth / object-index passes.
"""

from __future__ import annotations

import json
import sys
import time

RESULT_PREFIX = "ASSETKIT_RESULT "


def _objects_under(obj) -> list:
    out = [obj]
    for child in obj.children:
        out += _objects_under(child)
    return out


def render_one(bpy, job: dict, settings: dict) -> dict:
    t0 = time.perf_counter()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.world = bpy.data.worlds.new("World")
    result = bpy.ops.wm.usd_import(
        filepath=job["scene"],
        import_all_materials=True,
        create_world_material=True,
        import_usd_preview=True,
        set_frame_range=False,
        relative_path=False,
    )
    if "FINISHED" not in result:
        raise RuntimeError(f"Blender's USD importer failed on {job['scene']}")
    t_import = time.perf_counter() - t0
    cameras = [o for o in scene.objects if o.type == "CAMERA"]
    if not cameras:
        raise RuntimeError(f"{job['scene']} has no camera Blender could import")
    scene.camera = cameras[0]
    render = scene.render
    render.engine = "CYCLES"
    render.resolution_x, render.resolution_y = int(job["width"]), int(job["height"])
    render.resolution_percentage = 100
    render.film_transparent = False
    scene.cycles.device = settings["device"]
    scene.cycles.samples = int(settings["samples"])
    scene.cycles.use_denoising = bool(settings.get("denoise", False))
    scene.cycles.seed = 0
    scene.cycles.use_adaptive_sampling = False
    if settings.get("threads"):
        render.threads_mode = "FIXED"
        render.threads = int(settings["threads"])
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    by_name = {o.name: o for o in scene.objects}
    for name in job.get("shadow_catchers", []):
        if name in by_name:
            by_name[name].is_shadow_catcher = True
    for name, index in job.get("segmentation", {}).items():
        if name in by_name:
            for o in _objects_under(by_name[name]):
                o.pass_index = int(index)
    layer = scene.view_layers[0]
    layer.use_pass_z = bool(job.get("exr"))
    layer.use_pass_object_index = bool(job.get("exr"))
    fmt = render.image_settings
    t1 = time.perf_counter()
    if job.get("exr"):  # written by the render itself: only then does a multilayer file hold every pass
        if hasattr(fmt, "media_type"):  # Blender 5: multilayer EXR is a media type of its own
            fmt.media_type = "MULTI_LAYER_IMAGE"
        fmt.file_format = "OPEN_EXR_MULTILAYER"
        fmt.color_depth = "32"
        fmt.exr_codec = "ZIP"
        render.filepath = job["exr"]
        render.use_file_extension = False
        bpy.ops.render.render(write_still=True)
    else:
        bpy.ops.render.render(write_still=False)
    if hasattr(fmt, "media_type"):
        fmt.media_type = "IMAGE"
    fmt.file_format, fmt.color_mode, fmt.color_depth = "PNG", "RGB", "8"
    bpy.data.images["Render Result"].save_render(job["png"], scene=scene)
    t_render = time.perf_counter() - t1
    return {
        "scene": job["scene"],
        "png": job["png"],
        "exr": job.get("exr"),
        "seconds": time.perf_counter() - t0,
        "import_seconds": t_import,
        "render_seconds": t_render,
    }


def main(argv: list[str]) -> int:
    with open(argv[0]) as fh:
        spec = json.load(fh)
    import bpy

    for job in spec["jobs"]:
        try:
            out = render_one(bpy, job, spec)
        except Exception as exc:  # reported per scene; the caller keeps going with the others
            out = {"scene": job["scene"], "error": f"{type(exc).__name__}: {exc}"}
        sys.stdout.write(RESULT_PREFIX + json.dumps(out) + "\n")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
