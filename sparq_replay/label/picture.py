"""The top-down picture a person answers on: PyBullet's own camera over the workspace, from a logged state.

The camera looks straight down from high above the workspace's centre with a field of view that spans exactly the
action's workspace (``sim.task``: x in [X_MIN, X_MAX], y in [Y_MIN, Y_MAX]) on the plane of the cube's top face,
the face a person sees and clicks. :meth:`Picture.to_world` and :meth:`Picture.to_pixel` map between a pixel and
that plane through the same view and projection matrices the renderer is given (a plane parallel to the image is
mapped exactly; ``tests/test_label.py`` finds the cube's pixels in the renderer's segmentation mask and checks that
their centre is where :meth:`to_pixel` puts the cube). Image rows grow with world x falling (the far edge of the
table at the top) and columns with world y falling (the robot's left on the left, seen from behind it). The
picture's world holds the table and the cube only, so the arm never hides the cube; the last aim point is drawn
as a cross.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw

from sparq_replay.sim.bullet import ASSETS, Simulator
from sparq_replay.sim.env import AttemptState
from sparq_replay.sim.objects import ObjectTarget
from sparq_replay.sim.task import CUBE_SIZE, X_MAX, X_MIN, Y_MAX, Y_MIN, CubeTask

CAMERA_Z = 3.0
"""Camera height (m): high, so the cube's sides hardly show and its top face is where it lies."""
PLANE_Z = CUBE_SIZE
"""The plane clicks are mapped onto: the cube's top face."""


@dataclass(frozen=True)
class Picture:
    """The camera of the labelling page: ``size`` pixels square over the workspace."""

    size: int = 480

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(view, projection), row-major 4 x 4, as PyBullet builds them (it takes them column-major)."""
        cx, cy = (X_MIN + X_MAX) / 2, (Y_MIN + Y_MAX) / 2
        # Camera frame: looking down -z, image up = world +x, image right = world -y (a right-handed frame).
        view = np.array([[0, -1, 0, cy], [1, 0, 0, -cx], [0, 0, 1, -CAMERA_Z], [0, 0, 0, 1]], dtype=np.float64)
        distance = CAMERA_Z - PLANE_Z
        fy = distance / ((X_MAX - X_MIN) / 2)  # 1 / tan(half the field of view), image up = world x
        fx = distance / ((Y_MAX - Y_MIN) / 2)
        near, far = 1.0, CAMERA_Z + 1.0
        proj = np.array([[fx, 0, 0, 0], [0, fy, 0, 0], [0, 0, -(far + near) / (far - near),
                                                         -2 * far * near / (far - near)], [0, 0, -1, 0]])
        return view, proj

    def to_pixel(self, x: float, y: float) -> tuple[float, float]:
        """The (column, row) in pixels of the point (x, y) on the clicked plane (0, 0: the image's top-left
        corner; a pixel's centre is at +0.5)."""
        view, proj = self.matrices
        clip = proj @ view @ np.array([x, y, PLANE_Z, 1.0])
        ndc = clip[:2] / clip[3]
        return (float((ndc[0] + 1) / 2 * self.size), float((1 - ndc[1]) / 2 * self.size))

    def to_world(self, col: float, row: float) -> tuple[float, float]:
        """The point (m) on the clicked plane under a pixel position: :meth:`to_pixel` inverted exactly."""
        view, proj = self.matrices
        m = proj @ view
        ndc = np.array([2 * col / self.size - 1, 1 - 2 * row / self.size])
        lhs = m[:2, :2] - np.outer(ndc, m[3, :2])
        rhs = ndc * (m[3, 2] * PLANE_Z + m[3, 3]) - m[:2, 2] * PLANE_Z - m[:2, 3]
        x, y = np.linalg.solve(lhs, rhs)
        return (float(x), float(y))

    def inside(self, col: float, row: float) -> bool:
        return 0 <= col < self.size and 0 <= row < self.size  # pixel 480 of a 480-pixel picture is past its edge


PICTURED = ("cube", "objects")
"""The tasks whose scene the picture draws."""


class Renderer:
    """A PyBullet world of the table and the task's target only (the arm is not in the picture), rendered from a
    state: the cube, or the objects task's object of the state (``AttemptState.target``)."""

    def __init__(self, picture: Picture | None = None, task: str = "cube") -> None:
        if task not in PICTURED:
            raise ValueError(f"the picture draws the scenes of tasks {', '.join(PICTURED)}, not {task!r}")
        self.picture = picture or Picture()
        self.sim = Simulator()
        self.sim.load_urdf("table", ASSETS / "table.urdf", fixed=True)
        self.task: CubeTask | ObjectTarget = CubeTask(self.sim) if task == "cube" else ObjectTarget(self.sim, True)

    def render(self, state: AttemptState) -> tuple[np.ndarray, np.ndarray]:
        """RGB pixels [size, size, 3] and the segmentation mask (body ids) of the target at the state's pose."""
        if isinstance(self.task, ObjectTarget) and self.task.object_id != state.target:
            self.task.unload()
            self.task.load(state.target)
        self.task.place(*state.cube_pose)
        view, proj = self.picture.matrices
        n = self.picture.size
        _, _, rgba, _, seg = self.sim.client.getCameraImage(
            n, n, viewMatrix=view.T.flatten().tolist(), projectionMatrix=proj.T.flatten().tolist(),
            renderer=self.sim.client.ER_TINY_RENDERER, shadow=0, lightDirection=[0.3, 0.2, 1.0])
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(n, n, 4)[:, :, :3]
        return rgb, np.asarray(seg).reshape(n, n)

    def cube_mask(self, seg: np.ndarray) -> np.ndarray:
        return (seg & ((1 << 24) - 1)) == self.task.body

    def png(self, state: AttemptState) -> bytes:
        """The page's picture: the workspace from above, the cube where it lies, and the last aim point as a cross
        from the episode's second attempt on (at the first there is no earlier close to show)."""
        rgb, _ = self.render(state)
        image = Image.fromarray(rgb)
        draw = ImageDraw.Draw(image)
        if state.attempt > 0:
            col, row = self.picture.to_pixel(*state.aim)
            r = max(4, self.picture.size // 60)
            draw.line([(col - r, row - r), (col + r, row + r)], fill=(30, 90, 220), width=2)
            draw.line([(col - r, row + r), (col + r, row - r)], fill=(30, 90, 220), width=2)
        out = io.BytesIO()
        image.save(out, format="PNG")
        return out.getvalue()

    def close(self) -> None:
        self.sim.close()
