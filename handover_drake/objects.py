"""Objects to hand over: one YAML file each, everything else derived from it.

An object file names a mesh (any format trimesh reads), its mass, its colour
(optionally bands of other colours, such as the grey parts of the sugar box
that defeat the paper's colour filter, Sec. 3.2) and its symmetry group. From
it come the simulation model (SDF with OBJ visuals, convex collision, inertia
from the mesh at uniform density), the localizer's model and the grasp
candidates.

The frame of an object (O) is the frame of its mesh. The five objects of the
paper (Sec. 4) live in models/objects/<name>/<name>.yaml, written by
scripts/generate_objects.py; users pass the path of their own file wherever
an object name is accepted.
"""

import dataclasses
import functools
import hashlib
import logging
import re
from pathlib import Path

import numpy as np
import trimesh

from handover_drake.cache import cache_dir, written_as
from handover_drake.errors import UserInputError, load_yaml_file

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
OBJECTS_DIR = MODELS_DIR / "objects"
AXES = {"x": 0, "y": 1, "z": 2}
MAX_EXTENT = 1.0
"""m: an object the hands pass is smaller than this along every axis; a larger mesh is in other
units than metres (millimetres, most often)."""
MIN_EXTENT = 0.005
"""m: an object the fingertips can touch is at least this large along some axis; a smaller mesh
is in other units than metres (or scaled twice)."""
UNIT_SCALES = (1.0, 0.001, 0.01, 0.0254)
"""mesh_scale of a mesh in metres, millimetres, centimetres, inches: the fix an out-of-range
size suggests, the first that brings it within [MIN_EXTENT, MAX_EXTENT]."""
LOG = logging.getLogger(__name__)


@dataclasses.dataclass
class ColorBand:
    """Faces whose centroid lies in [lower, upper] along `axis` get `rgba`."""

    axis: str = "z"
    lower: float = 0.0
    upper: float = 0.0
    rgba: list[float] = dataclasses.field(default_factory=lambda: [0.5, 0.5, 0.5, 1.0])


@dataclasses.dataclass
class Symmetry:
    """The object's rotational symmetry about its own frame.

    `order` rotations by 2 pi k / order about `axis`; with `flip`, each also
    composed with a half turn about the next axis (x -> y, y -> z, z -> x),
    which gives the dihedral groups (a box is order 2 with flip: the 4
    rotations of Sec. 4, "invariant with respect to 180-degree rotations
    along x, y or z"). `continuous` marks a solid of revolution about `axis`,
    for which `order` is the sampling used wherever a finite group is needed.
    """

    axis: str = "z"
    order: int = 1
    flip: bool = False
    continuous: bool = False


@dataclasses.dataclass
class ObjectSpec:
    """The contents of an object YAML file."""

    name: str = ""
    mesh: str = ""
    mass: float = 0.0
    rgba: list[float] = dataclasses.field(default_factory=lambda: [0.8, 0.2, 0.2, 1.0])
    color_bands: list[ColorBand] = dataclasses.field(default_factory=list)
    symmetry: Symmetry = dataclasses.field(default_factory=Symmetry)
    mesh_scale: float = 1.0
    friction: float = 0.8


@dataclasses.dataclass(frozen=True)
class ObjectModel:
    """A loaded object: its spec, where it came from, and its mesh in metres."""

    spec: ObjectSpec
    yaml_path: Path
    mesh_path: Path

    @property
    def name(self) -> str:
        return self.spec.name

    @functools.cached_property
    def mesh(self) -> trimesh.Trimesh:
        """The mesh in the object frame, in metres, closed (:func:`checked_mesh`)."""
        return checked_mesh(self.mesh_path, self.spec.mesh_scale, self.yaml_path).copy()

    @property
    def dimensions(self) -> np.ndarray:
        """Axis-aligned extents in the object frame (m)."""
        return self.mesh.extents.copy()

    @property
    def diameter(self) -> float:
        """Largest distance between two vertices of the convex hull (m)."""
        hull = self.mesh.convex_hull.vertices
        return float(np.max(np.linalg.norm(hull[:, None] - hull[None], axis=-1)))

    @property
    def center_of_mass(self) -> np.ndarray:
        """p_OBcm_O at uniform density."""
        return np.asarray(self.mesh.center_mass, dtype=float)

    @property
    def inertia(self) -> np.ndarray:
        """Rotational inertia about the centre of mass, object axes (kg m^2)."""
        mesh = self.mesh
        return np.asarray(mesh.moment_inertia, dtype=float) * self.spec.mass / mesh.volume

    def symmetry_rotations(self) -> np.ndarray:
        """The finite symmetry group as an array (K, 3, 3) of R_OO', identity first."""
        return symmetry_rotations(self.spec.symmetry)


def _axis_rotation(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    rotation = np.eye(3)
    rotation[i, i], rotation[i, j], rotation[j, i], rotation[j, j] = c, -s, s, c
    return rotation


def symmetry_rotations(symmetry: Symmetry) -> np.ndarray:
    """The rotations of a :class:`Symmetry`, (K, 3, 3), identity first."""
    axis = AXES[symmetry.axis]
    cyclic = [_axis_rotation(axis, 2 * np.pi * k / symmetry.order) for k in range(symmetry.order)]
    if symmetry.flip:
        half_turn = _axis_rotation((axis + 1) % 3, np.pi)
        cyclic += [r @ half_turn for r in cyclic]
    return np.round(np.array(cyclic), 12)


def _validate(spec: ObjectSpec, source: Path) -> None:
    def bad(what: str) -> UserInputError:
        return UserInputError(f"{source}: {what}")

    if not re.fullmatch(r"[A-Za-z0-9_-]+", spec.name):
        raise bad(f"'name' {spec.name!r} must be letters, digits, _ and - (it names files)")
    if not spec.mesh:
        raise bad("'mesh' is missing; add mesh: <file readable by trimesh>")
    if not 0 < spec.mass < np.inf:
        raise bad(f"'mass' must be positive (kg), got {spec.mass}")
    for rgba in [spec.rgba] + [band.rgba for band in spec.color_bands]:
        if len(rgba) != 4 or not all(0.0 <= c <= 1.0 for c in rgba):
            raise bad(f"colour {rgba} must be four values r, g, b, a in [0, 1]")
    for band in spec.color_bands:
        if band.axis not in AXES or not band.lower < band.upper:
            raise bad(f"colour band {band} needs axis x|y|z and lower < upper")
    if spec.symmetry.axis not in AXES or spec.symmetry.order < 1:
        raise bad("symmetry needs axis x|y|z and order >= 1")
    if not 0 < spec.friction < np.inf or not 0 < spec.mesh_scale < np.inf:
        raise bad("'friction' and 'mesh_scale' must be positive numbers")


def read_mesh(path: Path) -> trimesh.Trimesh:
    """The triangle mesh in a file trimesh reads (obj, ply, stl, off, ...), or a UserInputError
    naming the file."""
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as error:  # noqa: BLE001 - trimesh raises many types for unreadable files
        reason = str(error).splitlines()[0] if str(error).strip() else type(error).__name__
        raise UserInputError(f"{path}: not a mesh ({reason}); give an obj/ply/stl/off") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise UserInputError(f"{path}: not a triangle mesh; give an obj/ply/stl/off with faces")
    if not np.all(np.isfinite(mesh.vertices)):
        raise UserInputError(f"{path}: the mesh has NaN or infinite vertices; export it again")
    return mesh


def checked_mesh(path: Path, scale: float, source: Path) -> trimesh.Trimesh:
    """The mesh of `path` times `scale`, in metres and closed, or a UserInputError naming `source`.

    Its extents must lie in [MIN_EXTENT, MAX_EXTENT] (else the units are wrong: the error
    suggests a mesh_scale from UNIT_SCALES); a mesh with
    holes (edges of one face only) has them filled, with a one-line warning (the inertia, the
    fingertips' touch and the localizer's signed distances need a closed surface); one that
    stays open or encloses no volume is refused. Closed shells that touch or overlap (a mug's
    body and handle, every edge shared by two faces or more) count as closed. Cached per
    file contents, so the warning is given once per process.
    """
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return _checked_mesh(path, digest, scale, source)


@functools.lru_cache(maxsize=32)
def _checked_mesh(path: Path, digest: str, scale: float, source: Path) -> trimesh.Trimesh:
    mesh = read_mesh(path)
    mesh.apply_scale(scale)
    size = float(np.max(mesh.extents))
    if not MIN_EXTENT <= size <= MAX_EXTENT:
        bound = (f"larger than {MAX_EXTENT:g} m" if size > MAX_EXTENT
                 else f"smaller than {MIN_EXTENT:g} m")
        fits = [s for s in UNIT_SCALES if MIN_EXTENT <= size / scale * s <= MAX_EXTENT]
        fix = f"set mesh_scale: {fits[0]:g}" if fits else "give the mesh in metres"
        raise UserInputError(
            f"{source}: the mesh is {size:.4g} m across (mesh_scale {scale:g}), {bound}; {fix}"
        )
    if not mesh.is_watertight:
        mesh.merge_vertices()
    open_edges = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
    if not mesh.is_watertight and open_edges > 0:
        trimesh.repair.fill_holes(mesh)
        if not mesh.is_watertight:
            raise UserInputError(
                f"{source}: the mesh {path.name} is not closed ({open_edges} open edges) and its "
                "holes cannot be filled; export a closed (watertight) mesh"
            )
        LOG.warning("warning: %s: the mesh %s had holes (%d open edges); filled them",
                    source, path.name, open_edges)
    trimesh.repair.fix_inversion(mesh)
    if not mesh.volume > 0.0:
        raise UserInputError(f"{source}: the mesh {path.name} encloses no volume; give a solid")
    return mesh


def registered_objects() -> list[str]:
    """Names of the objects shipped under models/objects."""
    return sorted(p.parent.name for p in OBJECTS_DIR.glob("*/*.yaml") if p.stem == p.parent.name)


def load_object(name_or_path: str | Path) -> ObjectModel:
    """Load a registered object by name, or an object YAML file by path."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml"):
        yaml_path = candidate.resolve()
        if not yaml_path.is_file():
            raise UserInputError(f"object file {candidate} does not exist")
    else:
        yaml_path = OBJECTS_DIR / str(name_or_path) / f"{name_or_path}.yaml"
        if not yaml_path.is_file():
            names = ", ".join(registered_objects())
            raise UserInputError(
                f"unknown object '{name_or_path}'; choose one of {names} or give an object .yaml"
            )
    spec = load_yaml_file(ObjectSpec, yaml_path)
    _validate(spec, yaml_path)
    mesh_path = (yaml_path.parent / spec.mesh).resolve()
    if not mesh_path.is_file():
        raise UserInputError(f"{yaml_path}: mesh file {mesh_path} does not exist")
    model = ObjectModel(spec=spec, yaml_path=yaml_path, mesh_path=mesh_path)
    model.mesh  # noqa: B018 - read and check the mesh now, before anything is simulated
    return model


def color_parts(model: ObjectModel) -> list[tuple[trimesh.Trimesh, list[float]]]:
    """Split the mesh into (part, rgba) by the colour bands; later bands win."""
    from trimesh.intersections import slice_mesh_plane

    pieces = [(model.mesh, list(model.spec.rgba))]
    for band in model.spec.color_bands:
        normal = np.zeros(3)
        normal[AXES[band.axis]] = 1.0
        split = []
        for piece, rgba in pieces:
            below = slice_mesh_plane(piece, normal, normal * band.lower, cap=False)
            above = slice_mesh_plane(piece, -normal, normal * band.upper, cap=False)
            inside = slice_mesh_plane(
                slice_mesh_plane(piece, -normal, normal * band.lower, cap=False),
                normal,
                normal * band.upper,
                cap=False,
            )
            for part, colour in ((below, rgba), (above, rgba), (inside, list(band.rgba))):
                if part is not None and len(part.faces) > 0:
                    split.append((part, colour))
        pieces = split
    return pieces


def fingerprint(model: ObjectModel) -> str:
    """A short hash of the object's YAML and mesh files (keys derived artefacts)."""
    digest = hashlib.sha256(model.yaml_path.read_bytes())
    digest.update(model.mesh_path.read_bytes())
    return digest.hexdigest()[:16]


SDF_FORMAT = 2
"""The version of write_sdf's output (2: the collision hull is rigid hydroelastic); a cached or
committed SDF of another version is written again."""


def _sdf_stamp(model: ObjectModel) -> str:
    """The comment that ties an SDF to its YAML, mesh and SDF_FORMAT."""
    return f"<!-- fingerprint: {fingerprint(model)}, format {SDF_FORMAT} -->"


def write_sdf(model: ObjectModel, out_dir: Path) -> Path:
    """Write the object's SDF with one OBJ visual per colour part.

    Collision is the convex hull of the mesh (Drake's `drake:declare_convex`), rigid
    hydroelastic for compliant fingertips (HandConfig.fingertip_hydroelastic_modulus);
    inertia is the mesh's at uniform density. Returns the SDF path.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    name = model.name
    visuals = []
    for index, (part, rgba) in enumerate(color_parts(model)):
        filename = f"{name}_visual_{index}.obj"
        with written_as(out_dir / filename) as path:
            part.export(path, include_normals=True)
        colour = " ".join(f"{c:.4g}" for c in rgba)
        visuals.append(
            f'      <visual name="visual_{index}">\n'
            f"        <geometry><mesh><uri>{filename}</uri></mesh></geometry>\n"
            f"        <material><diffuse>{colour}</diffuse></material>\n"
            "      </visual>"
        )
    collision_file = f"{name}_collision.obj"
    with written_as(out_dir / collision_file) as path:
        model.mesh.convex_hull.export(path, include_normals=True)
    com = " ".join(f"{c:.9g}" for c in model.center_of_mass)
    inertia = model.inertia
    mu = model.spec.friction
    sdf = f"""<?xml version="1.0"?>
<!-- Generated from {model.yaml_path.name} by handover_drake.objects.write_sdf. -->
{_sdf_stamp(model)}
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{name}">
    <link name="{name}">
      <inertial>
        <pose>{com} 0 0 0</pose>
        <mass>{model.spec.mass:.9g}</mass>
        <inertia>
          <ixx>{inertia[0, 0]:.9g}</ixx><ixy>{inertia[0, 1]:.9g}</ixy><ixz>{inertia[0, 2]:.9g}</ixz>
          <iyy>{inertia[1, 1]:.9g}</iyy><iyz>{inertia[1, 2]:.9g}</iyz><izz>{inertia[2, 2]:.9g}</izz>
        </inertia>
      </inertial>
{chr(10).join(visuals)}
      <collision name="collision">
        <geometry><mesh><uri>{collision_file}</uri><drake:declare_convex/></mesh></geometry>
        <drake:proximity_properties>
          <drake:rigid_hydroelastic/>
          <drake:mu_dynamic>{mu}</drake:mu_dynamic>
          <drake:mu_static>{mu}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
"""
    sdf_path = out_dir / f"{name}.sdf"
    with written_as(sdf_path) as path:
        path.write_text(sdf)
    return sdf_path


def object_sdf(model: ObjectModel) -> Path:
    """The SDF of an object.

    The one committed beside the YAML file when it was generated from the
    same YAML and mesh by the same SDF_FORMAT (its stamp comment matches); otherwise one
    generated once into the cache, keyed on both.
    """
    stamp = _sdf_stamp(model)
    committed = model.yaml_path.parent / f"{model.name}.sdf"
    if committed.is_file() and stamp in committed.read_text():
        return committed
    out_dir = cache_dir("objects", f"{model.name}-{fingerprint(model)}-{SDF_FORMAT}")
    sdf_path = out_dir / f"{model.name}.sdf"
    return sdf_path if sdf_path.is_file() else write_sdf(model, out_dir)
