"""``UsdPreviewSurface`` materials for garments (in the catalog) and mesh accessories (in
their payloads): one ``UsdUVTexture`` per map reading primvar ``st``; albedo sRGB, every other
map raw; normal maps decoded from [0,1] with scale 2, bias -1 (OpenGL convention);
displacement in metres, ``(d - midlevel) * scale``."""

from __future__ import annotations

MATERIAL_ROLES = ("albedo", "normal", "roughness", "metallic", "displacement", "opacity")


def author_preview_material(
    stage, path: str, textures: dict[str, str], displacement: tuple[float, float] | None = None
):
    """Define ``path`` (a ``UsdShade.Material``) on ``stage`` wired to ``textures``
    (role -> asset path as written in the layer); ``displacement`` = (scale m, midlevel)."""
    from pxr import Gf, Sdf, UsdShade

    mat = UsdShade.Material.Define(stage, path)
    surface = UsdShade.Shader.Define(stage, f"{path}/Surface")
    surface.CreateIdAttr("UsdPreviewSurface")
    surface.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(0)
    mat.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    if "displacement" in textures:
        mat.CreateDisplacementOutput().ConnectToSource(surface.ConnectableAPI(), "displacement")
    reader = UsdShade.Shader.Define(stage, f"{path}/TexCoord")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    st = reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    wiring = {  # role -> (surface input, its type, texture output, output type)
        "albedo": ("diffuseColor", Sdf.ValueTypeNames.Color3f, "rgb", Sdf.ValueTypeNames.Float3),
        "normal": ("normal", Sdf.ValueTypeNames.Normal3f, "rgb", Sdf.ValueTypeNames.Float3),
        "roughness": ("roughness", Sdf.ValueTypeNames.Float, "r", Sdf.ValueTypeNames.Float),
        "metallic": ("metallic", Sdf.ValueTypeNames.Float, "r", Sdf.ValueTypeNames.Float),
        "displacement": ("displacement", Sdf.ValueTypeNames.Float, "r", Sdf.ValueTypeNames.Float),
        "opacity": ("opacity", Sdf.ValueTypeNames.Float, "r", Sdf.ValueTypeNames.Float),
    }
    for role in MATERIAL_ROLES:
        if role not in textures:
            continue
        inp_name, inp_type, out_name, out_type = wiring[role]
        tex = UsdShade.Shader.Define(stage, f"{path}/{role.capitalize()}Texture")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(textures[role]))
        tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB" if role == "albedo" else "raw")
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st)
        if role == "normal":  # always OpenGL here: ingest converts DirectX maps
            tex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(2.0, 2.0, 2.0, 1.0))
            tex.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(-1.0, -1.0, -1.0, 0.0))
        elif role == "displacement":
            k, mid = displacement if displacement is not None else (1.0, 0.0)
            tex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(k, k, k, 1.0))
            tex.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(-mid * k, -mid * k, -mid * k, 0.0))
        out = tex.CreateOutput(out_name, out_type)
        surface.CreateInput(inp_name, inp_type).ConnectToSource(out)
    return mat
