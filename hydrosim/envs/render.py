"""``render_mode="rgb_array"``: frames of the arm through MuJoCo's OpenGL renderer, headless included.

MuJoCo chooses its OpenGL backend once, when it is imported (``MUJOCO_GL``), and hydrosim imports MuJoCo
before any environment exists, so this module makes its own context: ``MUJOCO_GL`` when it names one
(``egl``, ``osmesa``, ``glfw``), else GLFW where a display exists (``DISPLAY``), then EGL, then OSMesa. EGL
without a GPU is Mesa's software renderer (llvmpipe; Debian: libegl1, libegl-mesa0, libgl1-mesa-dri, which
CI installs in .ci/run). Where none works: :class:`RenderError`, one line naming the backends tried and what
to install (docs/envs.md, "Rendering").
"""

from __future__ import annotations

import importlib
import os

import mujoco
import numpy as np

BACKENDS = ("glfw", "egl", "osmesa")


class RenderError(RuntimeError):
    """No OpenGL backend could make a context (the message is one line)."""


def backend_order() -> list[str]:
    wanted = os.environ.get("MUJOCO_GL", "").lower().strip()
    if wanted in BACKENDS:
        return [wanted]
    return (["glfw"] if os.environ.get("DISPLAY") else []) + ["egl", "osmesa"]


def _context(width: int, height: int):
    tried = []
    for name in backend_order():
        try:
            ctx = importlib.import_module(f"mujoco.{name}").GLContext(width, height)
            ctx.make_current()
            return name, ctx
        except Exception as exc:  # a missing library raises ImportError, OSError, a PyOpenGL error, ...
            tried.append(f"{name} ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})")
    raise RenderError("render_mode='rgb_array': no OpenGL backend works here; tried " + "; ".join(tried)
                      + ". Headless Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri (EGL), "
                      "or set MUJOCO_GL=osmesa with libosmesa6")


class Renderer:
    """Offscreen RGB frames (height, width, 3) uint8 of a model's data, from MuJoCo's default free camera."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        width = min(int(width), model.vis.global_.offwidth)
        height = min(int(height), model.vis.global_.offheight)
        self.model, self.width, self.height = model, width, height
        self.backend, self._gl = _context(width, height)
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(model, self._camera)
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._pixels = np.zeros((height, width, 3), dtype=np.uint8)

    def frame(self, data: mujoco.MjData) -> np.ndarray:
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        mujoco.mjr_readPixels(self._pixels, None, self._rect, self._ctx)
        return np.flipud(self._pixels).copy()

    def close(self) -> None:
        if self._gl is not None:
            self._ctx.free()
            self._gl.free()
            self._gl = None
