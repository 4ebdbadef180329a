"""Applying visual perturbations (`dcct.envs.perturb`) to one env's model and renderers, and undoing them.

Reversible: `Perturber` records every model array it may change once, and restores them (and
re-uploads the texture, and removes its scene additions) before each new draw and whenever it is
switched off, so a clean scene renders bit-identically afterwards. Physics never reads these
arrays: qpos, qvel, the goal and every later state are the same as without a perturbation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from dcct.envs.mujoco_import import mujoco
from dcct.envs.perturb import DEFAULT_GEOM_RGB, PERTURBATIONS, episode_rng, parse_perturbations
from dcct.errors import DcctError

#: Sites kept clear of distractors: the goal marker, the block, the gripper.
KEEP_CLEAR_SITES = ("target0", "object0", "robot0:grip")
_TEXROLE_RGB = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)

# Model arrays a perturbation may change; recorded once, restored before every draw.
_MODEL_FIELDS = (
    "geom_rgba",
    "mat_rgba",
    "mat_texid",
    "light_dir",
    "light_diffuse",
    "light_ambient",
    "light_specular",
    "cam_pos",
    "cam_quat",
    "cam_fovy",
)
_HEADLIGHT_FIELDS = ("active", "ambient", "diffuse", "specular")


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, index: int) -> str:
    return mujoco.mj_id2name(model, kind, index) or ""


class Perturber:
    """Applies named perturbations to one env's model and renderer(s), and undoes them.

    `apply(seed)` restores the original scene, then draws each perturbation for that seed.
    `set(names)` changes which perturbations are applied (``()`` = none) and restores at once.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, renderers: Sequence[Any], names: Sequence[str] = ()):
        self.model, self.data = model, data
        self._renderers = list(renderers)
        self._original = {f: getattr(model, f).copy() for f in _MODEL_FIELDS}
        self._original_headlight = {f: np.copy(getattr(model.vis.headlight, f)) for f in _HEADLIGHT_FIELDS}
        self._original_tex_data = model.tex_data.copy()
        self._changed_texture: int | None = None
        self._edits: list[Callable[[mujoco.MjvScene], None]] = []
        self.names: tuple[str, ...] = ()
        self.seed: int | None = None

        geom_body = [_name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in model.geom_bodyid]
        geom_name = [_name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(model.ngeom)]
        self.table_geom = geom_body.index("table0")
        self.floor_geom = geom_name.index("floor0")
        robot = [
            g
            for g in range(model.ngeom)
            if geom_body[g].startswith("robot0:")
            and model.body_mocapid[model.geom_bodyid[g]] < 0
            and model.geom_rgba[g, 3] > 0
        ]
        block = [geom_name.index("object0")] if "object0" in geom_name else []
        self.color_geoms = [self.table_geom, self.floor_geom, *block, *robot]
        self.set(names)

    # -- what perturbations use -------------------------------------------------------------
    def visible_rgb(self, geom: int) -> np.ndarray:
        """The colour a geom is drawn in: its own, or its material's when its own is the default grey."""
        rgb = self._original["geom_rgba"][geom, :3]
        mat = self.model.geom_matid[geom]
        if mat >= 0 and np.array_equal(rgb, DEFAULT_GEOM_RGB):
            return np.array(self._original["mat_rgba"][mat, :3])
        return np.array(rgb)

    def table_top(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The table top's centre (x, y), half-extent (x, y) and height, world frame."""
        pos, size = self.data.geom_xpos[self.table_geom], self.model.geom_size[self.table_geom]
        return pos[:2].copy(), size[:2].copy(), float(pos[2] + size[2])

    def keep_clear_points(self) -> list[np.ndarray]:
        out = []
        for site in KEEP_CLEAR_SITES:
            sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, site)
            if sid >= 0:
                out.append(self.data.site_xpos[sid].copy())
        return out

    def add_scene_edit(self, edit: Callable[[mujoco.MjvScene], None]) -> None:
        """Run `edit` on the renderer's scene after every update_scene (extra geoms, lights)."""
        self._edits.append(edit)

    def set_table_and_floor_texture(self, face: Callable[[int], np.ndarray]) -> None:
        """Fill the model's spare cube texture with `face(size)` images; show it on table and floor."""
        model = self.model
        used = set(model.mat_texid[model.mat_texid >= 0].tolist())
        spare = [
            t
            for t in range(model.ntex)
            if model.tex_type[t] == mujoco.mjtTexture.mjTEXTURE_CUBE and t not in used and model.tex_nchannel[t] == 3
        ]
        if not spare:
            raise DcctError("the texture perturbation needs an unused RGB cube texture in the model; this one has none")
        tex = spare[0]
        width = int(model.tex_width[tex])
        start = model.tex_adr[tex]
        faces = model.tex_data[start : start + 6 * width * width * 3].reshape(6, width, width, 3)  # a view
        for i in range(6):
            faces[i] = face(width)
        for geom in (self.table_geom, self.floor_geom):
            mat = model.geom_matid[geom]
            model.mat_texid[mat, _TEXROLE_RGB] = tex
            model.mat_rgba[mat] = (1.0, 1.0, 1.0, 1.0)
        for renderer in self._renderers:
            renderer.upload_texture(model, tex)
        self._changed_texture = tex

    # -- applying and undoing ---------------------------------------------------------------
    def set(self, names: Sequence[str]) -> None:
        self.names = tuple(parse_perturbations(names)) if names else ()
        self.restore()

    def restore(self) -> None:
        """Put back the original model arrays, texture and scene: the clean scene, bit for bit."""
        for field, value in self._original.items():
            getattr(self.model, field)[...] = value
        for field, value in self._original_headlight.items():
            if field == "active":
                self.model.vis.headlight.active = int(value)
            else:
                getattr(self.model.vis.headlight, field)[:] = value
        if self._changed_texture is not None:
            self.model.tex_data[:] = self._original_tex_data
            for renderer in self._renderers:
                renderer.upload_texture(self.model, self._changed_texture)
            self._changed_texture = None
        self._edits = []
        for renderer in self._renderers:
            renderer.scene_hook = None
        self.seed = None
        mujoco.mj_camlight(self.model, self.data)  # camera and light poses in data follow the model

    def apply(self, seed: int) -> None:
        """Restore, then draw every selected perturbation for this episode seed."""
        self.restore()
        if not self.names:
            return
        self.seed = int(seed)
        for name in self.names:
            PERTURBATIONS[name].apply(self, episode_rng(name, self.seed))
        if self._edits:
            edits = list(self._edits)

            def hook(mjv_scene: mujoco.MjvScene) -> None:
                for edit in edits:
                    edit(mjv_scene)

            for renderer in self._renderers:
                renderer.scene_hook = hook
        mujoco.mj_camlight(self.model, self.data)
