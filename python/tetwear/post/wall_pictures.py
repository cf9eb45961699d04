"""Pictures of a worn wall as it stands at the end of a run: its exposed surface seen along its
thinnest direction (a plate from above), coloured by the debris fraction of each face's element.
A hole shows as a gap where neither the top nor the bottom face is left."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from tetwear.post.pictures import pyplot, save_png


def last_surface_file(out_dir: Path, wall: int) -> Path | None:
    files = sorted(p for p in Path(out_dir).glob(f"wall{wall}_*.vtu")
                   if re.fullmatch(rf"wall{wall}_\d+\.vtu", p.name))
    return files[-1] if files else None


def view_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre and principal axes (largest first) of a point cloud: the last axis is the view
    direction (the wall's thinnest extent)."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    return centre, vt[0], vt[1], vt[2]


def surface_picture(out_dir, wall: int, title: str, path: Path | None = None) -> Path | None:
    """Writes wall<i>_worn.png from the wall's last surface file; returns its path (None when the
    run wrote no surface for that wall)."""
    import meshio
    from matplotlib.collections import PolyCollection
    plt = pyplot()

    src = last_surface_file(Path(out_dir), wall)
    if src is None:
        return None
    mesh = meshio.read(src)
    tris = next((c.data for c in mesh.cells if c.type == "triangle"), None)
    if tris is None or len(tris) == 0:
        return None
    fraction = None
    if "debris_fraction" in mesh.cell_data:
        fraction = np.asarray(mesh.cell_data["debris_fraction"][0], dtype=float)
    centre, u, v, w = view_frame(mesh.points)
    rel = mesh.points - centre
    uv = np.stack([rel @ u, rel @ v], axis=1) * 1e3          # mm
    depth = (rel @ w)[tris].mean(axis=1)
    order = np.argsort(depth)                                  # painter's order: far faces first
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    coll = PolyCollection(uv[tris[order]], edgecolors="0.35", linewidths=0.15,
                          array=None if fraction is None else fraction[order],
                          cmap="inferno_r", facecolors="0.8" if fraction is None else None)
    if fraction is not None:
        coll.set_clim(0.0, 1.0)
    ax.add_collection(coll)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("mm")
    ax.set_ylabel("mm")
    ax.set_title(title)
    if fraction is not None:
        fig.colorbar(coll, ax=ax, label="debris / element volume")
    fig.tight_layout()
    path = Path(path) if path else Path(out_dir) / f"wall{wall}_worn.png"
    return save_png(fig, path, dpi=130)
