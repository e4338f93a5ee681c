"""3D animation of a result: ball, body and wheels, as GIF or MP4 frames drawn with matplotlib.

The scene is computed once from a :class:`SimResult` and the robot (:func:`build_scene`) and is
shared with the interactive HTML viewer (:mod:`ballbot.viewer`):

- the **ball** (radius r_k) centred at ``(x, y, r_k)``, with a two-colour pattern fixed in the
  ball so that rolling is visible. The 10-state models do not carry the ball's orientation; it
  is integrated here from rolling without slip, each recorded step turning the ball by the
  rotation vector ``(1 / r_k) e_z x dp`` (dp the step of the ball centre). Spin about the
  vertical is not modelled and not shown.
- the **body**, a cylinder along body z (R = Rz(psi) Ry(theta) Rx(phi)) from just above the
  wheels to ``max(2 l, ...)``, l the centre-of-mass height above the ball centre (marked by a
  dot), of radius ``max(0.75 r_k, 0.12 x its top)`` (the robot files give no body size);
- the **wheels** (or rollers), discs at the contact points of
  :func:`ballbot.drives.contact_geometry`, tangent to the ball, turning in the plane of their
  drive direction; shown at least 0.15 r_k in radius so that tiny rollers stay visible.

The camera follows the ball; the floor grid (0.25 m squares, or coarser for large robots) and
the ball's past path show the motion. Frames are rendered with the Agg canvas, with no display
and no pyplot, at times ``t_0 + k speed / fps``: each frame shows the last recorded sample at or
before its time (no interpolation). Writing GIF needs imageio (``pip install ballbot[anim]``),
MP4 also imageio-ffmpeg.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ballbot.drives import contact_geometry
from ballbot.errors import BallbotInputError
from ballbot.params import DirectDrive, RobotParams
from ballbot.resultfiles import atomic_write_bytes
from ballbot.simulation.result import SimResult

DEFAULT_FPS = 20.0
DEFAULT_MAX_FRAMES = 400
DEFAULT_SIZE = (640, 480)
_MIN_WHEEL_FRACTION = 0.15

BALL_COLORS = ("#d62728", "#f2f2f2")
BODY_COLOR = "#4a78b5"
WHEEL_COLOR = "#333333"


# --------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class RobotGeometry:
    """What is drawn of a robot, in body axes relative to the ball centre [m].

    Attributes
    ----------
    ball_radius : float
        r_k [m].
    com_height : float
        Body centre of mass above the ball centre, along body z [m].
    body_bottom, body_top : float
        Ends of the body cylinder along body z [m].
    body_radius : float
        Radius of the body cylinder [m].
    wheel_centers : ndarray, shape (n, 3)
        Centres of the wheel discs [m].
    wheel_axles : ndarray, shape (n, 3)
        Unit axle directions (normals of the discs).
    wheel_radius : float
        Drawn radius of the discs [m].
    """

    ball_radius: float
    com_height: float
    body_bottom: float
    body_top: float
    body_radius: float
    wheel_centers: np.ndarray
    wheel_axles: np.ndarray
    wheel_radius: float


def robot_geometry(robot: RobotParams) -> RobotGeometry:
    """The drawn geometry of a robot (see the module docstring)."""
    r = robot.ball.radius
    l_com = robot.body.com_height
    if isinstance(robot.drive, DirectDrive):
        centers = np.zeros((0, 3))
        axles = np.zeros((0, 3))
        r_w = 0.0
    else:
        points, directions = contact_geometry(robot.drive, r)
        r_w = max(float(robot.drive.actuator_radius), _MIN_WHEEL_FRACTION * r)
        normals = points / np.linalg.norm(points, axis=1, keepdims=True)
        centers = points + r_w * normals
        axles = np.cross(normals, directions)
        axles /= np.linalg.norm(axles, axis=1, keepdims=True)
    # The body starts above the ball and the wheels' top, and reaches past the centre of mass.
    wheel_top = float(np.max(centers[:, 2] + r_w)) if len(centers) else r
    bottom = max(1.05 * r, wheel_top + 0.02 * r)
    top = max(2.0 * l_com, bottom + 2.0 * r, l_com + 0.5 * r)
    return RobotGeometry(ball_radius=r, com_height=l_com, body_bottom=bottom, body_top=top,
                         body_radius=max(0.75 * r, 0.12 * top), wheel_centers=centers,
                         wheel_axles=axles, wheel_radius=r_w)


def body_rotations(result: SimResult) -> np.ndarray:
    """Body orientation R = Rz(psi) Ry(theta) Rx(phi) at each sample, shape (N, 3, 3)."""
    phi, theta, psi = (result.state(n) for n in ("phi", "theta", "psi"))
    cf, sf, ct, st, cp, sp = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta),
                              np.cos(psi), np.sin(psi))
    rot = np.empty((phi.shape[0], 3, 3))
    rot[:, 0, 0] = cp * ct
    rot[:, 0, 1] = cp * st * sf - sp * cf
    rot[:, 0, 2] = cp * st * cf + sp * sf
    rot[:, 1, 0] = sp * ct
    rot[:, 1, 1] = sp * st * sf + cp * cf
    rot[:, 1, 2] = sp * st * cf - cp * sf
    rot[:, 2, 0] = -st
    rot[:, 2, 1] = ct * sf
    rot[:, 2, 2] = ct * cf
    return rot


def _rodrigues(rotvec: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-15:
        return np.eye(3)
    k = rotvec / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def ball_rotations(result: SimResult, ball_radius: float) -> np.ndarray:
    """Ball orientation at each sample from rolling without slip, shape (N, 3, 3).

    Starts at the identity; step k turns the ball by ``(1 / r_k) e_z x (p_{k+1} - p_k)``.
    """
    p = result.position()
    rot = np.empty((p.shape[0], 3, 3))
    current = np.eye(3)
    rot[0] = current
    for k in range(1, p.shape[0]):
        dx, dy = p[k] - p[k - 1]
        if not (math.isfinite(dx) and math.isfinite(dy)):
            rot[k:] = current
            break
        current = _rodrigues(np.array([-dy, dx, 0.0]) / ball_radius) @ current
        rot[k] = current
    return rot


def frame_indices(time: np.ndarray, fps: float, speed: float = 1.0,
                  max_frames: int = DEFAULT_MAX_FRAMES) -> tuple[np.ndarray, float]:
    """Which recorded samples the frames show, and the playback speed used.

    Frame k is at ``t_0 + k speed / fps`` and shows the last sample at or before that time.
    When that gives more than ``max_frames`` frames, the speed is raised so the clip still
    covers the whole run in ``max_frames`` frames.

    Returns
    -------
    indices : ndarray of int, shape (F,)
    speed : float
        Simulated seconds per real second.
    """
    if not (fps > 0 and math.isfinite(fps)):
        raise BallbotInputError(f"fps must be a positive number, got {fps!r}")
    if not (speed > 0 and math.isfinite(speed)):
        raise BallbotInputError(f"speed must be a positive number, got {speed!r}")
    if max_frames < 1:
        raise BallbotInputError(f"max_frames must be >= 1, got {max_frames!r}")
    t = np.asarray(time, dtype=float)
    span = float(t[-1] - t[0])
    n = int(math.floor(span * fps / speed + 1e-9)) + 1
    if n > max_frames:
        speed = span * fps / max(max_frames - 1, 1)
        n = max_frames
    times = t[0] + np.arange(n) * speed / fps
    idx = np.searchsorted(t, times + 1e-9 * max(1.0, abs(span)), side="right") - 1
    return np.clip(idx, 0, t.size - 1), float(speed)


@dataclass(frozen=True)
class Scene:
    """Everything the animation and the viewer draw, at the frames' samples.

    Attributes
    ----------
    geometry : RobotGeometry
    time : ndarray, shape (F,)
        Time of each frame's sample [s].
    position : ndarray, shape (F, 2)
        Ball centre (x, y) [m].
    reference : ndarray, shape (F, 2)
        Reference position [m].
    body : ndarray, shape (F, 3, 3)
        Body orientation (body axes to world).
    ball : ndarray, shape (F, 3, 3)
        Ball orientation (ball axes to world).
    angles : ndarray, shape (F, 3)
        phi, theta, psi [rad].
    path : ndarray, shape (N, 2)
        The whole recorded path of the ball [m].
    path_time : ndarray, shape (N,)
        Its times [s].
    speed : float
        Playback speed (simulated seconds per real second).
    fps : float
        Frames per second.
    title : str
        Robot, model and controller, and the status if the run stopped early.
    """

    geometry: RobotGeometry
    time: np.ndarray
    position: np.ndarray
    reference: np.ndarray
    body: np.ndarray
    ball: np.ndarray
    angles: np.ndarray
    path: np.ndarray
    path_time: np.ndarray
    speed: float
    fps: float
    title: str

    @property
    def n_frames(self) -> int:
        """Number of frames F."""
        return int(self.time.shape[0])


def build_scene(result: SimResult, robot: RobotParams, *, fps: float = DEFAULT_FPS,
                speed: float = 1.0, max_frames: int = DEFAULT_MAX_FRAMES,
                title: str = "") -> Scene:
    """The scene of a result at the frames chosen by :func:`frame_indices`.

    Parameters
    ----------
    result : SimResult
    robot : RobotParams
        The robot simulated (its geometry is drawn).
    fps : float
        Frames per second of the animation.
    speed : float
        Simulated seconds per real second (raised if ``max_frames`` would be exceeded).
    max_frames : int
        Largest number of frames.
    title : str
        Caption; default robot | model | controller.
    """
    geom = robot_geometry(robot)
    idx, speed = frame_indices(result.time, fps, speed, max_frames)
    finite = np.all(np.isfinite(result.states), axis=1)
    idx = idx[finite[idx]]  # a diverged run: draw up to its last finite state
    if idx.size == 0:
        raise BallbotInputError("the result has no finite state to draw")
    if not title:
        title = f"{result.robot_name} | {result.plant_name} | {result.controller_name}"
        if not result.ok:
            title += f" | {result.status} at t = {result.t_end:.3g} s"
    angles = np.column_stack([result.state(n) for n in ("phi", "theta", "psi")])
    return Scene(
        geometry=geom, time=result.time[idx], position=result.position()[idx],
        reference=result.reference_position()[idx], body=body_rotations(result)[idx],
        ball=ball_rotations(result, geom.ball_radius)[idx], angles=angles[idx],
        path=result.position(), path_time=result.time, speed=speed, fps=float(fps),
        title=title,
    )


# --------------------------------------------------------------------------- drawing
def _circle(center: np.ndarray, normal: np.ndarray, radius: float, n: int) -> np.ndarray:
    """Points of a circle, shape (n, 3)."""
    a = np.cross(normal, [0.0, 0.0, 1.0])
    if np.linalg.norm(a) < 1e-6:
        a = np.cross(normal, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    s = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return center + radius * (np.outer(np.cos(s), a) + np.outer(np.sin(s), b))


def _view_half_width(geom: RobotGeometry) -> float:
    return 0.6 * max(geom.body_top + geom.ball_radius, 4.0 * geom.ball_radius)


def _grid_step(half: float) -> float:
    for step in (0.1, 0.25, 0.5, 1.0, 2.0, 5.0):
        if half / step <= 6:
            return step
    return 10.0


class FrameRenderer:
    """Draws frames of a scene on one reused matplotlib 3D figure (Agg).

    Parameters
    ----------
    scene : Scene
    size : (int, int)
        Width and height of a frame [px].
    elevation, azimuth : float
        Camera angles [deg].
    """

    def __init__(self, scene: Scene, size: tuple[int, int] = DEFAULT_SIZE,
                 elevation: float = 18.0, azimuth: float = -60.0) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        width, height = (int(v) for v in size)
        if width < 16 or height < 16:
            raise BallbotInputError(f"frame size must be at least 16 x 16 px, got {size}")
        self.scene = scene
        self.size = (width, height)
        self._dpi = 100.0
        self._fig = Figure(figsize=(width / self._dpi, height / self._dpi), dpi=self._dpi)
        self._canvas = FigureCanvasAgg(self._fig)
        self._ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0), projection="3d")
        self._view = (elevation, azimuth)
        g = scene.geometry
        nu, nv = 24, 12
        u = np.linspace(0.0, 2 * math.pi, nu + 1)
        v = np.linspace(0.0, math.pi, nv + 1)
        self._sphere = g.ball_radius * np.stack([np.outer(np.sin(v), np.cos(u)),
                                                 np.outer(np.sin(v), np.sin(u)),
                                                 np.outer(np.cos(v), np.ones_like(u))])
        from matplotlib.colors import to_rgba

        c0, c1 = (np.array(to_rgba(c)) for c in BALL_COLORS)
        iv, iu = np.meshgrid(np.arange(nv + 1), np.arange(nu + 1), indexing="ij")
        checker = ((iu // 3) + (iv // 3)) % 2 == 0
        self._ball_colors = np.where(checker[..., None], c0, c1)
        s = np.linspace(0.0, 2 * math.pi, 17)
        ring = np.column_stack([np.cos(s), np.sin(s)]) * g.body_radius
        self._body_lo = np.column_stack([ring, np.full(len(s), g.body_bottom)])
        self._body_hi = np.column_stack([ring, np.full(len(s), g.body_top)])
        self._wheels = [_circle(c, a, g.wheel_radius, 20)
                        for c, a in zip(g.wheel_centers, g.wheel_axles, strict=True)]

    def render(self, k: int) -> np.ndarray:
        """Frame ``k`` as an RGB image, shape (height, width, 3), uint8."""
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        sc, g, ax = self.scene, self.scene.geometry, self._ax
        ax.cla()
        x, y = sc.position[k]
        centre = np.array([x, y, g.ball_radius])
        half = _view_half_width(g)
        ax.set_xlim(x - half, x + half)
        ax.set_ylim(y - half, y + half)
        ax.set_zlim(0.0, 2 * half)
        ax.set_box_aspect((1.0, 1.0, 1.0), zoom=1.3)
        ax.view_init(elev=self._view[0], azim=self._view[1])
        ax.set_axis_off()

        step = _grid_step(half)
        for gx in np.arange(math.ceil((x - half) / step), math.floor((x + half) / step) + 1):
            ax.plot([gx * step] * 2, [y - half, y + half], [0, 0], color="0.8", lw=0.6)
        for gy in np.arange(math.ceil((y - half) / step), math.floor((y + half) / step) + 1):
            ax.plot([x - half, x + half], [gy * step] * 2, [0, 0], color="0.8", lw=0.6)
        shown = sc.path_time <= sc.time[k]
        trail = sc.path[shown]
        near = np.all(np.abs(trail - [x, y]) <= half, axis=1)
        trail = np.where(near[:, None], trail, np.nan)
        ax.plot(trail[:, 0], trail[:, 1], np.zeros(len(trail)), color="tab:blue", lw=1.2)
        rx, ry = sc.reference[k]
        if abs(rx - x) <= half and abs(ry - y) <= half:
            ax.plot([rx], [ry], [0.0], marker="x", color="tab:orange", ms=8, mew=2)

        sph = np.einsum("ij,jab->iab", sc.ball[k], self._sphere) + centre[:, None, None]
        ax.plot_surface(sph[0], sph[1], sph[2], facecolors=self._ball_colors, shade=True,
                        linewidth=0, antialiased=False, rstride=1, cstride=1)

        rot = sc.body[k]
        lo = self._body_lo @ rot.T + centre
        hi = self._body_hi @ rot.T + centre
        sides = [[lo[i], lo[i + 1], hi[i + 1], hi[i]] for i in range(len(lo) - 1)]
        polys = sides + [hi[:-1].tolist(), lo[:-1].tolist()]
        ax.add_collection3d(Poly3DCollection(polys, facecolors=BODY_COLOR, edgecolors="#2d4f7c",
                                             linewidths=0.3, alpha=0.95, shade=True))
        if self._wheels:
            discs = [w @ rot.T + centre for w in self._wheels]
            ax.add_collection3d(Poly3DCollection(discs, facecolors=WHEEL_COLOR,
                                                 edgecolors="black", linewidths=0.5))
        com = centre + rot[:, 2] * g.com_height
        ax.plot([com[0]], [com[1]], [com[2]], marker="o", color="gold", ms=6,
                markeredgecolor="black")

        phi, theta, psi = np.degrees(sc.angles[k])
        speed = "" if abs(sc.speed - 1.0) < 1e-9 else f"   (x{sc.speed:.3g} speed)"
        ax.text2D(0.02, 0.97, sc.title, transform=ax.transAxes, fontsize=8, va="top")
        ax.text2D(0.02, 0.04,
                  f"t = {sc.time[k]:6.2f} s{speed}\nx = {x:+.3f} m  y = {y:+.3f} m\n"
                  f"phi = {phi:+.2f} deg  theta = {theta:+.2f} deg  psi = {psi:+.1f} deg",
                  transform=ax.transAxes, fontsize=8, family="monospace")
        self._canvas.draw()
        return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()


def render_frames(scene: Scene, *, size: tuple[int, int] = DEFAULT_SIZE,
                  progress: Callable[[int], None] | None = None) -> list[np.ndarray]:
    """Every frame of a scene, each shape (height, width, 3), uint8."""
    renderer = FrameRenderer(scene, size)
    frames = []
    for k in range(scene.n_frames):
        frames.append(renderer.render(k))
        if progress is not None:
            progress(k)
    return frames


# --------------------------------------------------------------------------- files
def _imageio():
    try:
        import imageio.v3 as iio
    except ImportError:
        raise BallbotInputError("writing GIF or MP4 needs imageio (pip install 'ballbot[anim]')"
                                ) from None
    return iio


def require_writer(fmt: str) -> None:
    """Check that a GIF or MP4 can be written here, before any work (HTML needs nothing).

    Raises
    ------
    BallbotInputError
        One line naming the missing package and the install command.
    """
    if fmt == "html":
        return
    try:
        _imageio()
    except BallbotInputError:
        raise BallbotInputError(f"{fmt.upper()} output needs imageio: pip install "
                                "'ballbot[anim]'") from None
    if fmt == "mp4" and not has_mp4_support():
        encode_frames([], "mp4", 1.0)  # raises its one-line error


def has_mp4_support() -> bool:
    """Whether MP4 can be written (imageio and imageio-ffmpeg installed)."""
    return (importlib.util.find_spec("imageio") is not None
            and importlib.util.find_spec("imageio_ffmpeg") is not None)


def encode_frames(frames: Sequence[np.ndarray], fmt: str, fps: float) -> bytes:
    """GIF (looping) or MP4 (H.264) bytes of frames.

    Raises
    ------
    BallbotInputError
        If imageio (or, for MP4, imageio-ffmpeg) is not installed, or ``fmt`` is unknown.
    """
    iio = _imageio()
    if fmt == "gif":
        # Pillow's GIF writer: duration per frame in ms, loop=0 loops forever.
        return iio.imwrite("<bytes>", np.stack(frames), extension=".gif",
                           duration=1000.0 / fps, loop=0)
    if fmt == "mp4":
        if not has_mp4_support():
            raise BallbotInputError("writing .mp4 needs imageio-ffmpeg (pip install "
                                    "imageio-ffmpeg); write a .gif or .html instead")
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "animation.mp4"
            iio.imwrite(out, np.stack(frames), plugin="FFMPEG", fps=fps, codec="libx264",
                        macro_block_size=8)
            return out.read_bytes()
    raise BallbotInputError(f"unknown animation format '{fmt}' (use gif or mp4)")


def animation_format(path: str | Path) -> str:
    """``"gif"``, ``"mp4"`` or ``"html"`` from a file name, else a one-line error."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix in ("gif", "mp4", "html"):
        return suffix
    raise BallbotInputError(f"'{path}': unknown animation file type (use .gif, .mp4 or .html)")


def write_animation(result: SimResult, robot: RobotParams, path: str | Path, *,
                    fps: float = DEFAULT_FPS, speed: float = 1.0,
                    max_frames: int = DEFAULT_MAX_FRAMES, size: tuple[int, int] = DEFAULT_SIZE,
                    title: str = "", progress: Callable[[int], None] | None = None) -> Path:
    """Write a GIF or MP4 animation of a result (by the file's suffix), atomically.

    Parameters
    ----------
    result : SimResult
    robot : RobotParams
        The robot simulated.
    path : str or Path
        ``.gif`` or ``.mp4`` file.
    fps, speed, max_frames, title
        See :func:`build_scene`.
    size : (int, int)
        Frame width and height [px].
    progress : callable, optional
        Called with each frame's index after it is drawn.

    Returns
    -------
    Path
        The file written.
    """
    fmt = animation_format(path)
    if fmt == "html":
        raise BallbotInputError("use ballbot.viewer.write_viewer for .html")
    require_writer(fmt)  # the one-line error before any rendering
    scene = build_scene(result, robot, fps=fps, speed=speed, max_frames=max_frames, title=title)
    frames = render_frames(scene, size=size, progress=progress)
    return atomic_write_bytes(path, encode_frames(frames, fmt, fps))
