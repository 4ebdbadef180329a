"""Visual robustness perturbations: seeded changes to what the cameras see, never to the physics.

Each perturbation has a name (see `PERTURBATIONS`) and is drawn anew at every reset from a random
generator seeded by (the perturbation's name, the episode's reset seed) only, so every method and
every policy evaluated on the same seeds sees the same changed scenes.

How they act (all numbers are the defaults of the dataclasses below):

- ``color-easy`` / ``color-hard``: new RGB for the table, the floor, the block (Push,
  Pick-and-Place) and every visible robot link, set in ``model.geom_rgba`` (a geom's own colour
  wins over its material's in MuJoCo unless it is the default 0.5 grey, so this works for the
  material-coloured table, floor and block too). easy: the original colour, each channel
  shifted by a uniform draw in +-0.2 (clipped to [0, 1]); hard: uniform random colours.
- ``lighting``: the model's light(s) get a new direction (tilted up to 60 degrees from straight
  down, any azimuth) and grey levels (diffuse 0.2-1.0, ambient 0-0.4, specular 0-0.5); the
  headlight is on with probability 0.5 (diffuse 0-0.5, ambient 0-0.15, specular 0-0.3); and 0 to
  2 extra directional lights (tilt up to 75 degrees, diffuse 0.1-0.5, specular 0-0.3) are added
  to the renderer's scene. So 1 to 4 lights are active (the stock scene has 2).
- ``camera-easy`` / ``camera-hard``: the eye-to-hand camera (``external_camera_0``) moves by a
  random vector (uniform direction, length uniform in 0-20 mm / 0-50 mm), turns about a random
  axis (angle uniform in 0-2 / 0-5 degrees) and its vertical field of view changes by a uniform
  draw in +-2 / +-5 degrees (``model.cam_pos``, ``cam_quat``, ``cam_fovy``).
- ``distractors``: 1 to 3 static objects (box, sphere, cylinder or capsule; half-sizes 15-30 mm;
  uniform random colour; random yaw) standing on the table top, at least 5 cm inside its edges
  and 8 cm (horizontally) from the goal, the block, the gripper's start and each other. They are
  extra geoms appended to the renderer's ``mujoco.MjvScene`` after ``update_scene``, so they are
  drawn by both cameras but do not exist for the physics: no contact, no mass, and the model's
  arrays are untouched.
- ``texture``: a procedural pattern (checker, stripes or smooth noise, in two random colours,
  made with numpy) on the table and the floor. The Fetch models give those geoms no texture and a
  compiled model cannot gain one, but they hold an unused cube texture (``texture_block``): its
  ``tex_data`` is overwritten, the table's and floor's materials point at it (``mat_texid``,
  with their ``mat_rgba`` set to white so the pattern shows at its own colours), and the texture
  is uploaded again to each renderer's GL context with ``mujoco.mjr_uploadTexture``. MuJoCo maps
  cube textures by direction from the geom's centre: the table top shows the pattern in
  perspective, the floor (a plane through its centre) shows the texture's middle rows as rays.

`dcct.envs.perturber.Perturber` applies them to an env's model and renderers, and undoes them.
"""

from __future__ import annotations

import zlib
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from dcct.envs.mujoco_import import mujoco
from dcct.errors import DcctError

EYE_TO_HAND_CAMERA = "external_camera_0"
#: A geom's own colour that means "use the material's colour" (MuJoCo's default grey).
DEFAULT_GEOM_RGB = np.array([0.5, 0.5, 0.5], np.float32)


def episode_rng(name: str, seed: int) -> np.random.Generator:
    """The generator for one perturbation in one episode: a function of (name, seed) only."""
    if seed < 0:
        raise DcctError(f"perturbation seeds must be non-negative, got {seed}")
    return np.random.default_rng([zlib.crc32(name.encode()), int(seed)])


class Scene(Protocol):
    """What a perturbation edits: one env's model and rendered scene (`dcct.envs.perturber.Perturber`)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    color_geoms: list[int]

    def visible_rgb(self, geom: int) -> np.ndarray: ...
    def table_top(self) -> tuple[np.ndarray, np.ndarray, float]: ...
    def keep_clear_points(self) -> list[np.ndarray]: ...
    def add_scene_edit(self, edit: Callable[[mujoco.MjvScene], None]) -> None: ...
    def set_table_and_floor_texture(self, face: Callable[[int], np.ndarray]) -> None: ...


@dataclass(frozen=True)
class Perturbation(ABC):
    """A named, seeded visual change; `apply` edits a `Scene`."""

    name: str

    @abstractmethod
    def apply(self, scene: Scene, rng: np.random.Generator) -> None:
        """Draw this episode's change from `rng` and write it into `scene`."""


@dataclass(frozen=True)
class ColorPerturbation(Perturbation):
    """Random RGB for the table, floor, block and robot links."""

    shift: float | None = 0.2
    """Each channel moves by U(-shift, shift) from the original colour; None: uniform random colours."""

    def apply(self, scene: Scene, rng: np.random.Generator) -> None:
        model = scene.model
        for geom in scene.color_geoms:
            if self.shift is None:
                rgb = rng.uniform(0.0, 1.0, 3)
            else:
                rgb = np.clip(scene.visible_rgb(geom) + rng.uniform(-self.shift, self.shift, 3), 0.0, 1.0)
            rgb = rgb.astype(np.float32)
            if np.array_equal(rgb, DEFAULT_GEOM_RGB):  # would mean "use the material's colour"
                rgb[0] += 1e-3
            model.geom_rgba[geom, :3] = rgb


def _down_tilted(rng: np.random.Generator, max_tilt_deg: float) -> np.ndarray:
    tilt = np.deg2rad(rng.uniform(0.0, max_tilt_deg))
    azimuth = rng.uniform(0.0, 2 * np.pi)
    return np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), -np.cos(tilt)])


@dataclass(frozen=True)
class LightingPerturbation(Perturbation):
    """New direction and intensity for the model's lights, the headlight on or off, extra lights."""

    max_tilt_deg: float = 60.0
    diffuse: tuple[float, float] = (0.2, 1.0)
    ambient: tuple[float, float] = (0.0, 0.4)
    specular: tuple[float, float] = (0.0, 0.5)
    headlight_on: float = 0.5
    """Probability that the headlight stays on."""
    headlight_diffuse: tuple[float, float] = (0.0, 0.5)
    headlight_ambient: tuple[float, float] = (0.0, 0.15)
    headlight_specular: tuple[float, float] = (0.0, 0.3)
    max_extra_lights: int = 2
    extra_max_tilt_deg: float = 75.0
    extra_diffuse: tuple[float, float] = (0.1, 0.5)
    extra_specular: tuple[float, float] = (0.0, 0.3)

    def apply(self, scene: Scene, rng: np.random.Generator) -> None:
        model = scene.model
        for light in range(model.nlight):
            model.light_dir[light] = _down_tilted(rng, self.max_tilt_deg)
            model.light_diffuse[light] = rng.uniform(*self.diffuse)
            model.light_ambient[light] = rng.uniform(*self.ambient)
            model.light_specular[light] = rng.uniform(*self.specular)
        head = model.vis.headlight
        head.active = int(rng.random() < self.headlight_on)
        head.diffuse[:] = rng.uniform(*self.headlight_diffuse)
        head.ambient[:] = rng.uniform(*self.headlight_ambient)
        head.specular[:] = rng.uniform(*self.headlight_specular)
        extras = [
            (
                _down_tilted(rng, self.extra_max_tilt_deg),
                rng.uniform(*self.extra_diffuse),
                rng.uniform(*self.extra_specular),
            )
            for _ in range(rng.integers(0, self.max_extra_lights + 1))
        ]
        if extras:
            scene.add_scene_edit(lambda mjv_scene: _add_lights(mjv_scene, extras))


def _add_lights(mjv_scene: mujoco.MjvScene, lights: list[tuple[np.ndarray, float, float]]) -> None:
    for direction, diffuse, specular in lights:
        if mjv_scene.nlight >= len(mjv_scene.lights):
            return
        light = mjv_scene.lights[mjv_scene.nlight]
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        light.pos[:] = -3.0 * direction
        light.dir[:] = direction
        light.ambient[:] = 0.0
        light.diffuse[:] = diffuse
        light.specular[:] = specular
        light.attenuation[:] = (1.0, 0.0, 0.0)
        light.cutoff, light.exponent = 180.0, 0.0
        light.headlight, light.castshadow, light.texid, light.id = 0, 0, -1, -1
        mjv_scene.nlight += 1


@dataclass(frozen=True)
class CameraPerturbation(Perturbation):
    """A random shift, turn and field-of-view change of the eye-to-hand camera."""

    max_shift_mm: float = 20.0
    """Shift length, uniform in [0, max_shift_mm] millimetres, in a uniformly random direction."""
    max_rotation_deg: float = 2.0
    """Turn about a uniformly random axis through the camera, angle uniform in [0, max] degrees."""
    max_fovy_deg: float = 2.0
    """The vertical field of view changes by U(-max, max) degrees (stock: 43.3)."""
    camera: str = EYE_TO_HAND_CAMERA

    def apply(self, scene: Scene, rng: np.random.Generator) -> None:
        model = scene.model
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera)
        if cam < 0:
            raise DcctError(f"the model has no camera {self.camera!r} to perturb")
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        model.cam_pos[cam] = model.cam_pos[cam] + direction * rng.uniform(0.0, self.max_shift_mm) / 1000.0
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        turn, quat = np.zeros(4), np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, axis, np.deg2rad(rng.uniform(0.0, self.max_rotation_deg)))
        mujoco.mju_mulQuat(quat, model.cam_quat[cam], turn)  # turn in the camera's own frame
        model.cam_quat[cam] = quat
        model.cam_fovy[cam] = model.cam_fovy[cam] + rng.uniform(-self.max_fovy_deg, self.max_fovy_deg)


_SHAPES = ("box", "sphere", "cylinder", "capsule")


@dataclass(frozen=True)
class DistractorPerturbation(Perturbation):
    """1-3 static, visual-only objects on the table top (extra geoms in the rendered scene)."""

    count: tuple[int, int] = (1, 3)
    half_size: tuple[float, float] = (0.015, 0.03)
    """Metres: box half-sides, sphere/cylinder/capsule radius and half-length."""
    edge_margin: float = 0.05
    """Metres kept from the table's edges."""
    clearance: float = 0.08
    """Horizontal metres kept from the goal, the block, the gripper's start and each other."""

    def apply(self, scene: Scene, rng: np.random.Generator) -> None:
        centre, half, top = scene.table_top()
        low, high = centre - half + self.edge_margin, centre + half - self.edge_margin
        taken = [p[:2] for p in scene.keep_clear_points()]
        geoms = []
        for _ in range(rng.integers(self.count[0], self.count[1] + 1)):
            shape = _SHAPES[rng.integers(len(_SHAPES))]
            a, b, c = rng.uniform(*self.half_size, 3)
            rgba = np.append(rng.uniform(0.0, 1.0, 3), 1.0)
            yaw = rng.uniform(0.0, 2 * np.pi)
            for _attempt in range(100):
                xy = rng.uniform(low, high)
                if all(np.linalg.norm(xy - p) >= self.clearance for p in taken):
                    break
            else:
                continue  # no room left; fewer distractors
            taken.append(xy)
            if shape == "box":
                size, height = (a, b, c), c
            elif shape == "sphere":
                size, height = (a, a, a), a
            elif shape == "cylinder":
                size, height = (a, a, b), b
            else:  # capsule, upright: half-length b plus the cap radius a
                size, height = (a, a, b), a + b
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]))
            geoms.append(
                (
                    getattr(mujoco.mjtGeom, f"mjGEOM_{shape.upper()}"),
                    np.array(size),
                    np.array([xy[0], xy[1], top + height]),
                    mat,
                    rgba.astype(np.float32),
                )
            )
        if geoms:
            scene.add_scene_edit(lambda mjv_scene: _add_geoms(mjv_scene, geoms))


def _add_geoms(mjv_scene: mujoco.MjvScene, geoms: list[tuple[Any, ...]]) -> None:
    for kind, size, pos, mat, rgba in geoms:
        if mjv_scene.ngeom >= mjv_scene.maxgeom:
            return
        geom = mjv_scene.geoms[mjv_scene.ngeom]
        mujoco.mjv_initGeom(geom, kind, size, pos, mat, rgba)
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        mjv_scene.ngeom += 1


@dataclass(frozen=True)
class TexturePerturbation(Perturbation):
    """A procedural pattern (checker, stripes, noise) on the table and the floor."""

    patterns: tuple[str, ...] = ("checker", "stripes", "noise")
    cells: tuple[int, int] = (3, 12)
    """Checker squares / stripe pairs / noise grid cells across one texture face."""

    def apply(self, scene: Scene, rng: np.random.Generator) -> None:
        kind = self.patterns[rng.integers(len(self.patterns))]
        colours = rng.uniform(0.0, 1.0, (2, 3))
        n = int(rng.integers(self.cells[0], self.cells[1] + 1))
        scene.set_table_and_floor_texture(lambda size: _pattern(kind, colours, n, size, rng))


def _pattern(kind: str, colours: np.ndarray, n: int, size: int, rng: np.random.Generator) -> np.ndarray:
    """A size x size x 3 uint8 image of `kind` in the two `colours`."""
    v, u = np.mgrid[0:size, 0:size] / size
    if kind == "checker":
        mix = (np.floor(u * n) + np.floor(v * n)) % 2
    elif kind == "stripes":
        angle = rng.uniform(0.0, np.pi)
        mix = np.floor((u * np.cos(angle) + v * np.sin(angle)) * 2 * n) % 2
    else:  # smooth value noise with a little grain
        grid = rng.uniform(0.0, 1.0, (n + 1, n + 1))
        x, y = u * n, v * n
        i, j = np.floor(x).astype(int), np.floor(y).astype(int)
        fx, fy = x - i, y - j
        top = grid[j, i] * (1 - fx) + grid[j, i + 1] * fx
        bottom = grid[j + 1, i] * (1 - fx) + grid[j + 1, i + 1] * fx
        mix = np.clip(top * (1 - fy) + bottom * fy + rng.normal(0.0, 0.05, (size, size)), 0.0, 1.0)
    image = colours[0] * (1 - mix[..., None]) + colours[1] * mix[..., None]
    out: np.ndarray = np.round(image * 255).astype(np.uint8)
    return out


PERTURBATIONS: dict[str, Perturbation] = {
    p.name: p
    for p in (
        ColorPerturbation("color-easy", shift=0.2),
        ColorPerturbation("color-hard", shift=None),
        LightingPerturbation("lighting"),
        CameraPerturbation("camera-easy", max_shift_mm=20.0, max_rotation_deg=2.0, max_fovy_deg=2.0),
        CameraPerturbation("camera-hard", max_shift_mm=50.0, max_rotation_deg=5.0, max_fovy_deg=5.0),
        DistractorPerturbation("distractors"),
        TexturePerturbation("texture"),
    )
}


def parse_perturbations(text: str | Sequence[str]) -> list[str]:
    """``"color-hard,camera-easy"`` (or a list of names; ``all`` = every one) -> the names, in order."""
    parts = [p.strip() for p in text.split(",")] if isinstance(text, str) else [str(p).strip() for p in text]
    names: list[str] = []
    for part in filter(None, parts):
        if part == "all":
            chosen = list(PERTURBATIONS)
        elif part in PERTURBATIONS:
            chosen = [part]
        else:
            raise DcctError(f"unknown perturbation {part!r}; choose from {', '.join(PERTURBATIONS)} (or all)")
        names.extend(n for n in chosen if n not in names)
    if not names:
        raise DcctError(f"no perturbation named; choose from {', '.join(PERTURBATIONS)} (or all)")
    return names
