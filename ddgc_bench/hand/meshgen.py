"""Barrett BH8-280 link meshes, built by code from convex primitives.

Four link meshes, each in its GraspIt! link body frame (``docs/reference/barrett-bh8-280.md`` §8), in
metres: ``palm`` (hand base), ``knuckle`` (``link1``, turns with the spread DOF), ``proximal``
(``link2``) and ``distal`` (``link3``). Every part is a convex hull of a few chosen points (boxes,
cylinders, rounded boxes = hulls of small spheres); parts are combined with exact manifold3d
booleans, so each result is a closed, consistently oriented 2-manifold.

The dimensions below (mm, link frame) were chosen to match the published vertex bounding boxes and
the outline of the real links (joint axes, pads, palm face at z = 0, finger slots). The packaged
OBJ files are written by :func:`write_assets`; ``python -m ddgc_bench.hand.meshgen`` regenerates
them. Everyone else uses :func:`load_link_meshes`.
"""

from __future__ import annotations

import argparse
import logging
import os
from importlib import metadata
from functools import lru_cache
from pathlib import Path

import manifold3d
import numpy as np
import trimesh

from ddgc_bench.errors import MeshError, unknown_name_error
from ddgc_bench.io import atomic_write_text

__all__ = [
    "LINK_NAMES",
    "MESH_DIR",
    "build_link_meshes",
    "write_assets",
    "load_link_meshes",
    "load_link_mesh",
    "mesh_to_obj_text",
    "manifold_version",
    "obj_header_version",
    "main",
]

log = logging.getLogger(__name__)

#: Link mesh names, in the order palm → fingertip.
LINK_NAMES = ("palm", "knuckle", "proximal", "distal")
#: Folder of the packaged OBJ files.
MESH_DIR = Path(__file__).resolve().parent / "assets" / "meshes"

_MM = 1.0e-3
_DECIMALS = 7  # OBJ coordinates in metres, 0.1 µm resolution
_M = manifold3d.Manifold


# ---------------------------------------------------------------------------------------------
# point sets and convex primitives (mm)
# ---------------------------------------------------------------------------------------------


def _hull(*point_sets) -> _M:
    """Convex hull of the union of ``(n, 3)`` point sets."""
    pts = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in point_sets])
    return _M.hull_points(pts)


def _box_pts(lo, hi) -> np.ndarray:
    """``(8, 3)`` corners of the axis-aligned box ``lo..hi``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    g = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
    return lo + g * (hi - lo)


def _arc(n: int, a0: float = 0.0, a1: float = 2 * np.pi) -> np.ndarray:
    """``(n,)`` angles from ``a0`` to ``a1``; a full circle omits the repeated end."""
    full = np.isclose(a1 - a0, 2 * np.pi)
    return np.linspace(a0, a1, n, endpoint=not full)


def _ring(axis: int, center, radius: float, n: int, a0: float = 0.0, a1: float = 2 * np.pi):
    """``(n, 3)`` points on a circle of ``radius`` around ``center`` in the plane normal to ``axis``.

    The in-plane coordinates are the two other axes in cyclic order (axis z → (x, y), x → (y, z),
    y → (z, x)); the angle is measured from the first of them.
    """
    u, v = (axis + 1) % 3, (axis + 2) % 3
    t = _arc(n, a0, a1)
    p = np.tile(np.asarray(center, float), (len(t), 1))
    p[:, u] += radius * np.cos(t)
    p[:, v] += radius * np.sin(t)
    return p


def _cylinder_pts(axis: int, center, radius: float, lo: float, hi: float, n: int,
                  a0: float = 0.0, a1: float = 2 * np.pi) -> np.ndarray:
    """Points of a (partial) cylinder along ``axis`` spanning ``lo..hi`` on that axis."""
    c0 = np.array(center, float)
    c1 = c0.copy()
    c0[axis], c1[axis] = lo, hi
    return np.concatenate([_ring(axis, c0, radius, n, a0, a1), _ring(axis, c1, radius, n, a0, a1)])


def _sphere_pts(radius: float, n_lon: int = 8, n_lat: int = 3) -> np.ndarray:
    """Points of a coarse UV sphere: the two poles plus ``n_lat`` rings of ``n_lon`` points."""
    rows = [np.array([[0.0, 0.0, radius], [0.0, 0.0, -radius]])]
    for k in range(1, n_lat + 1):
        phi = np.pi * k / (n_lat + 1)
        rows.append(
            np.stack(
                [
                    radius * np.sin(phi) * np.cos(_arc(n_lon) + 0.5 * k * 2 * np.pi / n_lon),
                    radius * np.sin(phi) * np.sin(_arc(n_lon) + 0.5 * k * 2 * np.pi / n_lon),
                    np.full(n_lon, radius * np.cos(phi)),
                ],
                axis=1,
            )
        )
    return np.concatenate(rows)


def _rounded(skeleton, radius: float, n_lon: int = 8, n_lat: int = 3) -> np.ndarray:
    """Points whose hull is the skeleton's hull grown by ``radius`` (hull of small spheres)."""
    sk = np.asarray(skeleton, float).reshape(-1, 3)
    return (sk[:, None, :] + _sphere_pts(radius, n_lon, n_lat)[None]).reshape(-1, 3)


def _prism_pts(outline_xy, z0: float, z1: float) -> np.ndarray:
    """Points of a prism over a 2-D ``(n, 2)`` outline in the x-y plane, z in ``z0..z1``."""
    o = np.asarray(outline_xy, float)
    return np.concatenate([np.c_[o, np.full(len(o), z0)], np.c_[o, np.full(len(o), z1)]])


def _circle_xy(cx: float, cy: float, r: float, n: int, a0=0.0, a1=2 * np.pi) -> np.ndarray:
    """``(n, 2)`` points of a circle (arc) in the x-y plane."""
    t = _arc(n, a0, a1)
    return np.c_[cx + r * np.cos(t), cy + r * np.sin(t)]


# ---------------------------------------------------------------------------------------------
# the four links (mm, GraspIt! link body frames)
# ---------------------------------------------------------------------------------------------


def _palm() -> _M:
    """Palm: base drum, central column, palm plate (face at z = 0), thumb clevis with its slot."""
    # base drum below the plate (motor housing): r 44.5, axis z
    base = _hull(_cylinder_pts(2, (0, 0, 0), 44.5, -72.75, -37.6, 40))
    # palm plate: the drum circle cut to |y| <= 26.6, top edge chamfered down to z = -3.2
    t = _arc(14, -np.arcsin(26.6 / 44.5), np.arcsin(26.6 / 44.5))
    half = np.c_[44.5 * np.cos(t), 44.5 * np.sin(t)]
    outline = np.concatenate([half, -half])
    t_top = _arc(14, -np.arcsin(23.0 / 41.8), np.arcsin(23.0 / 41.8))
    half_top = np.c_[41.8 * np.cos(t_top), 41.8 * np.sin(t_top)]
    top = np.concatenate([half_top, -half_top])
    plate = _hull(_prism_pts(outline, -12.1, -3.2), _prism_pts(top, 0.0, 0.0))
    # central column joining plate and drum; its far end (+y) slopes down under the plate
    column = _hull(
        _box_pts((-12.5, -60.0, -37.6), (12.5, 41.9, -12.1)),
        _box_pts((-12.5, -65.1, -31.0), (12.5, -65.1, -12.1)),
        _box_pts((-12.5, 26.6, -3.2), (12.5, 30.0, -3.2)),
        _box_pts((-12.5, 40.0, -8.0), (12.5, 41.9, -10.0)),
    )
    # thumb clevis: cylinder along x around the thumb's first flexion axis (y = -50, z = -3.05)
    axis_c = (0.0, -50.0, -3.05)
    clevis = _hull(
        _cylinder_pts(0, axis_c, 15.0, -12.3, 12.3, 28, 0.0, np.pi),
        _box_pts((-12.3, -65.1, -12.1), (12.3, -35.0, -3.05)),
    )
    slot = _hull(
        _cylinder_pts(0, axis_c, 14.0, -2.7, 4.3, 24),
        _box_pts((-2.7, -70.0, -17.0), (4.3, -50.0, 20.0)),
    )
    # pockets in the drum top around the two spread axes (x = ±25), where the knuckle hubs sit
    pockets = _hull(_cylinder_pts(2, (25.0, 0.0, 0.0), 9.0, -42.2, -37.0, 20)) + _hull(
        _cylinder_pts(2, (-25.0, 0.0, 0.0), 9.0, -42.2, -37.0, 20)
    )
    return (base + plate + column + clevis) - slot - pockets


def _knuckle() -> _M:
    """Knuckle (link1): bar with its spread hub (axis y at x = -50) and the clevis head around
    the proximal joint axis (z at the origin) with the slot the proximal link turns in."""
    h = 12.3  # half thickness (z)
    bar = _hull(
        _cylinder_pts(1, (-50.0, 0.0, 0.0), h, -33.9, -9.1, 24, -np.pi, 0.0),
        _box_pts((-50.0, -33.9, -h), (-20.0, -9.1, h)),
    )
    hub = _hull(_cylinder_pts(1, (-50.0, 0.0, 0.0), 9.0, -38.9, -3.9, 20))
    head_xy = np.concatenate(
        [
            _circle_xy(0.0, 0.0, 15.0, 14, 0.0, np.deg2rad(150.0)),
            [[-23.0, -9.1], [-23.0, -33.9], [0.0, -33.5], [13.4, -26.7], [15.0, -23.7]],
        ]
    )
    head = _hull(_prism_pts(head_xy, -h, h))
    slot_corners = [[-17.5, -1.0], [-17.5, 20.0], [20.0, 20.0], [20.0, -11.9], [10.8, -11.9]]
    slot_xy = np.concatenate([_circle_xy(0.0, 0.0, 14.0, 20), slot_corners])
    slot = _hull(_prism_pts(slot_xy, -4.3, 2.7))
    pin_holes = _hull(_cylinder_pts(2, (0, 0, 0), 5.0, 2.0, 9.7, 16)) + _hull(
        _cylinder_pts(2, (0, 0, 0), 5.0, -11.3, -3.6, 16)
    )
    return (bar + hub + head) - slot - pin_holes


def _proximal() -> _M:
    """Proximal link (link2): tapered plate between the two joint axes, joint drums, and the
    rounded body whose +y face is the inner (grasping) face."""
    plate = _hull(
        _prism_pts(_circle_xy(-70.0, 0.0, 12.5, 28), -3.0, 3.0),
        _prism_pts(_circle_xy(0.0, 0.0, 9.5, 24), -3.0, 3.0),
    )
    plate_tip = _hull(
        _prism_pts(_circle_xy(0.0, 0.0, 9.5, 24, -0.5 * np.pi, 0.5 * np.pi), -4.6, 3.0),
        _box_pts((-12.0, -9.9, -4.6), (-12.0, 9.9, 3.0)),
    )
    drum = _hull(_cylinder_pts(2, (-70.0, 0.0, 0.0), 10.0, -10.5, 10.5, 28))
    pin = _hull(_cylinder_pts(2, (0.0, 0.0, 0.0), 5.0, -7.7, 10.0, 16))
    r = 4.0

    def pad_y(x):  # inner face through GraspIt!'s two proximal virtual contacts
        return 13.78 - 0.0528 * (x + 43.14)

    def back_y(x):
        return -11.5 + 0.04 * (x + 50.0)

    sk = []
    for x in (-51.0, -14.5):
        for y in (back_y(x) + r, pad_y(x) - r):
            for z in (-9.8 + r, 9.8 - r):
                sk.append((x, y, z))
    body = _hull(_rounded(sk, r))
    return plate + plate_tip + drum + pin + body


def _distal() -> _M:
    """Distal link (link3): fork around the distal joint axis (z at the origin), finger body with
    the inner pad on +y, rounded fingertip and the nail on the back."""
    r = 4.0
    zs = 11.5 - r
    sk = []
    # round proximal end: circle r 9.5 about the joint axis
    for a in _arc(7, 0.5 * np.pi, 1.5 * np.pi):
        for z in (-zs, zs):
            sk.append(((9.5 - r) * np.cos(a), (9.5 - r) * np.sin(a), z))
    # stations along the finger: (x, back y, pad y, half height z)
    for x, yb, yp, hz in (
        (10.0, -8.6, 9.5, 11.5),
        (18.3, -7.7, 11.0, 11.5),
        (35.0, -6.2, 11.0, 11.5),
        (45.0, -5.2, 10.0, 11.5),
        (50.0, -4.6, 9.2, 11.0),
    ):
        for y in (yb + r, yp - r):
            for z in (-(hz - r), hz - r):
                sk.append((x, y, z))
    # fingertip
    for y, hz in ((3.0, 8.0), (-1.5, 8.0)):
        for z in (-(hz - r), hz - r):
            sk.append((57.5 - r, y, z))
    body = _hull(_rounded(sk, r))
    gap = _hull(_box_pts((-12.0, -12.0, -5.0), (10.0, 12.0, 3.0)))
    pin_holes = _hull(_cylinder_pts(2, (0, 0, 0), 5.0, 2.0, 8.0, 16)) + _hull(
        _cylinder_pts(2, (0, 0, 0), 5.0, -8.0, -4.0, 16)
    )
    # groove along the back (-y) of the finger, and the nail seat near the tip
    groove = _hull(_box_pts((16.0, -12.0, -7.5), (41.0, -5.0, 7.5))) + _hull(
        _box_pts((41.0, -12.0, -8.0), (62.0, -3.9, 8.0))
    )
    nail = _hull(_box_pts((41.0, -3.9, -7.5), (59.0, -3.0, 7.5)))
    return ((body - gap - pin_holes - groove) + nail)


_BUILDERS = {"palm": _palm, "knuckle": _knuckle, "proximal": _proximal, "distal": _distal}


# ---------------------------------------------------------------------------------------------
# conversion, canonical form, OBJ text
# ---------------------------------------------------------------------------------------------


def _canonical(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Round to the OBJ resolution, sort vertices and faces so the output is order-independent.

    vertices ``(n, 3) float64`` (m), faces ``(f, 3) int`` → same, canonical. Each face is rotated
    (not reflected) so its smallest index comes first, which keeps the winding.
    """
    v = np.round(vertices, _DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0
    uniq, inverse = np.unique(v, axis=0, return_inverse=True)
    f = inverse.reshape(-1)[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    shift = np.argmin(f, axis=1)
    idx = (shift[:, None] + np.arange(3)[None]) % 3
    f = np.take_along_axis(f, idx, axis=1)
    f = f[np.lexsort(f.T[::-1])]
    return uniq, f


def _manifold_to_trimesh(m: _M, name: str) -> trimesh.Trimesh:
    mesh = m.to_mesh()
    verts = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3] * _MM
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    if len(faces) == 0:
        raise MeshError(f"link mesh '{name}' came out empty; check its primitive dimensions in meshgen.py")
    v, f = _canonical(verts, faces)
    return trimesh.Trimesh(v, f, process=False)


def manifold_version() -> str:
    """Version of the installed manifold3d (recorded in the OBJ header: booleans and hulls of
    another version may triangulate differently)."""
    try:
        return metadata.version("manifold3d")
    except metadata.PackageNotFoundError:
        return "unknown"


def obj_header_version(text: str) -> str | None:
    """The manifold3d version recorded in an OBJ written by :func:`mesh_to_obj_text`, or None."""
    for line in text.splitlines()[:5]:
        if line.startswith("# manifold3d "):
            return line.split()[2]
    return None


def mesh_to_obj_text(mesh: trimesh.Trimesh, name: str) -> str:
    """OBJ text with fixed float formatting (metres, 7 decimals) and 1-based triangle faces."""
    lines = [
        f"# ddgc-bench Barrett BH8-280 link '{name}' (metres, GraspIt! link frame)",
        "# generated by ddgc_bench.hand.meshgen from primitives; regenerate with "
        "`python -m ddgc_bench.hand.meshgen`",
        f"# manifold3d {manifold_version()}",
        f"o {name}",
    ]
    lines += [f"v {x:.{_DECIMALS}f} {y:.{_DECIMALS}f} {z:.{_DECIMALS}f}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    return "\n".join(lines) + "\n"


def build_link_meshes() -> dict[str, trimesh.Trimesh]:
    """Build the four link meshes from primitives (deterministic; a few hundred vertices each).

    Returns ``{name: Trimesh}`` for :data:`LINK_NAMES`, vertices in metres in the link frame,
    canonically ordered and rounded exactly as :func:`write_assets` writes them.
    """
    return {name: _manifold_to_trimesh(_BUILDERS[name](), name) for name in LINK_NAMES}


def write_assets(out_dir: str | Path | None = None) -> dict[str, Path]:
    """Write ``{palm,knuckle,proximal,distal}.obj`` to ``out_dir`` (default: the packaged folder).

    Returns ``{name: path}``. Writes atomically; byte-identical output on every run.
    """
    out = Path(out_dir) if out_dir is not None else MESH_DIR
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, mesh in build_link_meshes().items():
        path = out / f"{name}.obj"
        atomic_write_text(path, mesh_to_obj_text(mesh, name))
        os.chmod(path, 0o644)  # package data: readable by all (the atomic temp file is 0600)
        paths[name] = path
        log.info("wrote %s (%d vertices, %d faces)", path, len(mesh.vertices), len(mesh.faces))
    return paths


def _read_obj(path: Path) -> trimesh.Trimesh:
    """Parse our own OBJ output (``v`` and triangle ``f`` lines) without any vertex merging."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise MeshError(
            f"cannot read link mesh {path}: {exc.strerror}; run `python -m ddgc_bench.hand.meshgen`"
        ) from None
    verts, faces = [], []
    for line in text.splitlines():
        if line.startswith("v "):
            verts.append([float(t) for t in line.split()[1:4]])
        elif line.startswith("f "):
            faces.append([int(t.split("/")[0]) - 1 for t in line.split()[1:4]])
    if not verts or not faces:
        raise MeshError(
            f"link mesh {path} has no vertices or faces; run `python -m ddgc_bench.hand.meshgen`"
        )
    return trimesh.Trimesh(np.array(verts), np.array(faces, dtype=np.int64), process=False)


@lru_cache(maxsize=None)
def _load_cached(name: str, mesh_dir: str) -> trimesh.Trimesh:
    return _read_obj(Path(mesh_dir) / f"{name}.obj")


def load_link_mesh(name: str, mesh_dir: str | Path | None = None) -> trimesh.Trimesh:
    """One packaged link mesh (metres, link frame). Returns a copy; the parse is cached."""
    if name not in LINK_NAMES:
        raise unknown_name_error("hand link mesh", name, LINK_NAMES)
    return _load_cached(name, str(Path(mesh_dir) if mesh_dir is not None else MESH_DIR)).copy()


def load_link_meshes(mesh_dir: str | Path | None = None) -> dict[str, trimesh.Trimesh]:
    """The four packaged link meshes ``{name: Trimesh}`` (fast path; no geometry is built)."""
    return {name: load_link_mesh(name, mesh_dir) for name in LINK_NAMES}


def main(argv: list[str] | None = None) -> int:
    """``python -m ddgc_bench.hand.meshgen [--out DIR]``: regenerate the packaged link meshes."""
    parser = argparse.ArgumentParser(prog="python -m ddgc_bench.hand.meshgen", description=main.__doc__)
    parser.add_argument("--out", default=None, help="output folder (default: the packaged assets/meshes)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    write_assets(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
