"""Wavefront OBJ meshes made fit for meshcat's browser code before they are sent.

meshcat parses an OBJ file with wwobjloader2, which makes one three.js
geometry per object, group or material of the file, and then merges them all
into one with ``BufferGeometryUtils.mergeBufferGeometries``. That merge
refuses geometries whose attributes differ: when some faces have texture
coordinates (``f v/vt/vn``) and others none (``f v//vn``, ``f v``), three.js
logs *mergeBufferGeometries() failed ... make sure all geometries have the
same number of attributes* (or *make sure "uv" attribute exists among all
geometries, or in none of them*), meshcat throws, and the link is silently
missing from the replay (meshcat-dev/meshcat#197).

:func:`obj_for_meshcat` rewrites such a file so that every face uses the same
attributes: texture coordinates are dropped when faces mix them (the replay
colours meshes from the URDF and never textures an OBJ, so nothing visible is
lost), and normals likewise (three.js then computes them). Files whose faces
agree are sent unchanged.

Like :mod:`synergy_pin.viewer.collada`, this works around meshcat 0.3.2's
browser code and can go when meshcat merges only compatible geometries: patch
``synergy_pin.viewer.bodies.obj_for_meshcat`` to return the file as it is and
run ``pytest tests/test_viewer.py -k mixed_attributes``; with meshcat 0.3.2
the OBJ case fails with three.js's merge error in the console.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["obj_for_meshcat"]


def obj_for_meshcat(path: str | Path) -> str:
    """The OBJ text of ``path`` with the same vertex attributes on every face.

    Raises ``OSError`` if the file cannot be read and ``ValueError`` if it
    holds no faces (nothing meshcat could draw).
    """
    raw = Path(path).read_bytes()
    # OBJ is ASCII; stray bytes (in comments, names) must not cost the mesh.
    text = raw.decode("utf-8", errors="replace").replace("\\\r\n", " ").replace("\\\n", " ")
    lines = text.splitlines()

    uv_flags: set[bool] = set()
    normal_flags: set[bool] = set()
    n_faces = 0
    for line in lines:
        words = line.split()
        if not words or words[0] != "f":
            continue
        n_faces += 1
        for corner in words[1:]:
            parts = corner.split("/")
            uv_flags.add(len(parts) > 1 and parts[1] != "")
            normal_flags.add(len(parts) > 2 and parts[2] != "")
    if n_faces == 0:
        raise ValueError("the file holds no faces ('f' lines): not a mesh meshcat can draw")
    drop_uv = len(uv_flags) > 1
    drop_normals = len(normal_flags) > 1
    if not (drop_uv or drop_normals):
        return text

    out: list[str] = []
    for line in lines:
        words = line.split()
        if words and ((drop_uv and words[0] == "vt") or (drop_normals and words[0] == "vn")):
            continue
        if words and words[0] in ("f", "l"):
            out.append(" ".join([words[0], *(_corner(c, drop_uv, drop_normals) for c in words[1:])]))
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def _corner(corner: str, drop_uv: bool, drop_normals: bool) -> str:
    """One ``v[/vt[/vn]]`` reference without the dropped attributes."""
    parts = corner.split("/")
    v = parts[0]
    vt = "" if drop_uv or len(parts) < 2 else parts[1]
    vn = "" if drop_normals or len(parts) < 3 else parts[2]
    if vn:
        return f"{v}/{vt}/{vn}"
    return f"{v}/{vt}" if vt else v
