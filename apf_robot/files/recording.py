"""Rerun recordings of runs, for playback with ``rerun FILE.rrd``.

Imported only when a run is recorded. The entity paths (stable) are listed, with their
archetypes, timelines and the runs that log them, in `apf_robot.files.entities.ENTITIES`,
the one home of those paths: the recorder logs to no other (docs/recordings.md's table is
generated from it).

The field (``field/plane_K`` images, ``field/surface``) is logged at the start, at the end
of each trial, and while water fills (at most once per `FIELD_EVERY` filled minima).
``log10 U`` is computed from the runner's overflow-free potentials
(`apf_robot.method.potentials`), so a potential beyond float64 (``2^1024``, about
``1.8e308``) is shown like any other, at the top of the colour range: recording never
stops a run, whatever the size of its potentials. Of a trial's filled minima at most
`EVENTS_PER_TRIAL` are logged one by one as events, the rest are counted (a value beyond
float64 is written ``2^1100.3``). A lidar's scans and the particle filter's cloud are kept
once per `apf_robot.params.SCAN_PERIOD_S` (1 s) of simulated time.

With ``spawn=True`` a native rerun viewer is started and fed live from the same stream as
the file (it needs a screen; the CLI checks for one first).

Timelines: ``trial`` and ``step`` (sequences; ``step`` counts decisions across the run),
and ``sim_time`` (duration) for continuous runs. Robot poses are decimated to the runner's
``pose_period_s`` (5 Hz by default) and sent in batches with ``send_columns``.

The file is written to a temporary name beside the target and renamed when the recording is
closed (flushed, with its footer): on success, on an error and on Ctrl-C alike. Before the
rename the file is read back: a recording that rerun could not finish (a full disk: no
footer, a cut message) or that did not close within `CLOSE_TIMEOUT_S` is a
[`WriteError`][apf_robot.errors.WriteError] naming the file, and nothing is kept. rerun's
own log lines are off (``RUST_LOG=off``, unless ``RUST_LOG`` is set) so that its coloured
errors do not land on stderr: the one-line error says what failed.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
import threading
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

os.environ.setdefault("RUST_LOG", "off")  # before rerun starts its logger: see the docstring
import rerun as rr  # noqa: E402
import rerun.blueprint as rrb  # noqa: E402

from apf_robot._version import __version__  # noqa: E402
from apf_robot.errors import WriteError
from apf_robot.files import entities as E
from apf_robot.files.results import default_mode, target_of, temp_prefix
from apf_robot.grid.belief import opaque_cells
from apf_robot.maze.model import maze_space  # noqa: E402
from apf_robot.maze.world import World  # noqa: E402
from apf_robot.method.potentials import Potentials, as_potentials  # noqa: E402
from apf_robot.params import SCAN_PERIOD_S  # noqa: E402  # one scan kept per period
from apf_robot.robot.frame import Frame  # noqa: E402
from apf_robot.signals import shielded

if TYPE_CHECKING:
    from apf_robot.robot.lidar import Scan

CLOSE_TIMEOUT_S = 60.0  # rerun's writer blocks for ever once a write has failed

FIELD_EVERY = 250  # filled minima between field snapshots while water fills
EVENTS_PER_TRIAL = 20
WARN_KINDS = ("push", "misreport", "recovery", "mapping")
DECADES_ABOVE = 12.0  # the colour range spans this many decades above the start's minimum

# a small viridis-like ramp, so recordings need no plotting library
_RAMP = np.array(
    [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float
)


LOG10_2 = float(np.log10(2.0))
LOG10_FLOOR = -300.0  # log10 U shown for U <= 1e-300 (zero and negative potentials too)


def log10_field(field: np.ndarray | Potentials) -> np.ndarray:
    """``log10 U`` per state, for potentials of any size: float64 ``(n,)``, at least
    `LOG10_FLOOR` (``U <= 1e-300``, zero and negative ``U`` included), ``+inf`` at an
    obstacle. Values float64 holds are taken as float64 (``log10 max(U, 1e-300)``, so a
    field within float64 is drawn as it always was); beyond, from ``log2 U``, which
    `Potentials.log2` gives for any size."""
    pots = field if isinstance(field, Potentials) else None
    if pots is not None:
        fits = pots.fits_float()
        if fits.all():
            field = pots.to_float()
        else:
            out = np.full(pots.shape, LOG10_FLOOR)
            big = ~fits & (pots.mantissa > 0)  # beyond float64: 2^1024 or more
            out[big] = pots[big].log2() * LOG10_2
            out[fits] = log10_field(pots[fits].to_float())
            return out
    with np.errstate(divide="ignore"):
        values: np.ndarray = np.log10(np.maximum(np.asarray(field, dtype=float), 1e-300))
    return values


def shown(u: float | Potentials) -> str:
    """One potential as an event writes it: ``%.4g``, or ``2^x`` beyond float64."""
    if isinstance(u, Potentials):
        sign = "-" if float(u.mantissa.reshape(-1)[0]) < 0 else ""
        return f"{sign}2^{float(u.log2().reshape(-1)[0]):.1f}"
    return f"{u:.4g}"


def _unfinished(path: Path) -> str | None:
    """Why the recording at ``path`` is not a whole one (empty, no footer, a message cut
    short), or None: the file is read back as rerun reads it."""
    from rerun.chunk import RrdReader

    if path.stat().st_size == 0:
        return "the file is empty"
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reader = RrdReader(str(path))
            for _ in reader.stream():
                pass
    except Exception:  # noqa: BLE001 - any failure to read back is the same verdict
        return "it is cut short"
    if any("no footer" in str(w.message) for w in caught):
        return "it has no footer"
    return None


def blueprint(has_key: bool, continuous: bool = False) -> rrb.Blueprint:
    """The maze above the field (one view per key plane: two images at the same place
    would hide each other); the surface, the per-trial series (and for a robot, its
    localisation error) and the events beside them."""
    planes = [
        rrb.Spatial2DView(
            origin=E.FIELD_PLANES[0].path, name="potential, no key" if has_key else "potential"
        )
    ]
    if has_key:
        planes.append(rrb.Spatial2DView(origin=E.FIELD_PLANES[1].path, name="potential, with key"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Spatial2DView(origin="world", name="maze"), rrb.Horizontal(*planes)),
            rrb.Vertical(
                rrb.Spatial3DView(origin=E.SURFACE.path, name="surface"),
                rrb.TimeSeriesView(origin="stats", name="per trial"),
                *(
                    [rrb.TimeSeriesView(origin="localization", name="localisation error (m)")]
                    if continuous
                    else []
                ),
                rrb.TextLogView(origin=E.EVENTS.path, name="events"),
            ),
        ),
        collapse_panels=True,
    )


class Recorder:
    """Records one simulation (grid or continuous) to ``path``; use as a context manager."""

    def __init__(
        self,
        path: str | Path,
        world: World,
        frame: Frame,
        meta: dict[str, Any],
        field: np.ndarray | Potentials,
        *,
        continuous: bool = False,
        spawn: bool = False,
    ):
        self.path = Path(path)
        self.target = target_of(path)  # through a symbolic link: its target is replaced
        self.world, self.frame, self.continuous = world, frame, continuous
        self.space = maze_space(world)
        self._stream: rr.RecordingStream | None = None  # None once closed
        tmp: str | None = None
        try:
            self.mode = stat.S_IMODE(os.stat(self.target).st_mode)  # kept when replacing
        except OSError:
            self.mode = default_mode()
        try:
            # a unique name: two runs recording to the same file never share a partial one
            fd, tmp = tempfile.mkstemp(
                dir=self.target.parent, prefix=temp_prefix(self.target.name), suffix=".partial"
            )
            self.tmp = Path(tmp)
            os.close(fd)
            rec = rr.RecordingStream("apf_robot", recording_id=f"{world.name}-{meta['seed']}")
            self._stream = rec
            if spawn:  # a live native viewer as well as the file, from the same stream
                rec.spawn(connect=False)
                rec.set_sinks(
                    rr.FileSink(self.tmp),
                    rr.GrpcSink(),
                    default_blueprint=blueprint(world.has_key, continuous),
                )
            else:
                rec.save(self.tmp, default_blueprint=blueprint(world.has_key, continuous))
            self._begin(world, meta, field)
        except BaseException:
            if self._stream is not None:
                self._disconnect(self._stream)
            self._stream = None
            if tmp is not None:
                Path(tmp).unlink(missing_ok=True)
            raise

    @property
    def rec(self) -> rr.RecordingStream:
        """The open stream; logging to a closed recording is a bug, said as one."""
        if self._stream is None:
            raise RuntimeError("the recording is closed")
        return self._stream

    def _begin(self, world: World, meta: dict[str, Any], field: np.ndarray | Potentials) -> None:
        self._untouched = as_potentials(field).copy()
        lg = log10_field(field)
        finite = lg[np.isfinite(lg) & (self._untouched.mantissa > 0)]
        self.lo = float(finite.min()) if finite.size else 0.0
        self.hi = self.lo + DECADES_ABOVE
        self.step = 0
        self.sim_time = 0.0
        self.trial = 0
        self._since_field = 0
        self._trial_events = 0
        self._buf: list[tuple[Any, ...]] = []
        self._events: list[tuple[Any, ...]] = []
        self._waypoints: list[tuple[Any, ...]] = []
        self._seen: list[tuple[Any, ...]] = []
        self._scans: list[tuple[float, np.ndarray]] = []
        self._next_scan = 0.0  # the trial's clock from which the next scan is kept
        self._next_cloud = 0.0  # the trial's clock from which the next cloud is kept
        self._next_map = 0.0  # ... and the next occupancy map
        self._seen_path: list[Any] = []
        self._clouds: list[tuple[float, np.ndarray]] = []
        self._path: list[Any] = [self.frame.centre(*world.start)]
        self._opaque = opaque_cells(world)  # what sensing can find (an unknown world)
        self._believed = -1  # walls believed in when last logged (-1: never)
        meta = dict(meta, apf_robot_version=__version__, rerun_sdk_version=rr.__version__)
        self.rec.log(
            E.META.path,
            rr.TextDocument(json.dumps(meta, indent=2, default=str), media_type="text/markdown"),
            static=True,
        )
        self._static_world()
        self._time()
        self.log_field(field)

    # --------------------------------------------------------------------- lifecycle

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: object, tb: object) -> None:
        if exc_type is not None:
            self.event(f"run ended early: {exc_type.__name__}", "ERROR")
        self.close()

    def close(self) -> None:
        if self._stream is None:
            return
        with shielded():  # a second signal waits until the file is whole or gone
            self._close()

    def _close(self) -> None:
        assert self._stream is not None
        try:
            self._flush_positions()
            rec, self._stream = self._stream, None
            if not self._disconnect(rec):  # flushes and writes the footer
                raise WriteError(
                    f"{self.path}: the recording was not finished within {CLOSE_TIMEOUT_S:g} s "
                    "(is the disk full?); nothing was kept"
                )
            problem = _unfinished(self.tmp)
            if problem:
                raise WriteError(
                    f"{self.path}: the recording could not be written ({problem}; is the disk "
                    "full?); nothing was kept"
                )
            os.chmod(self.tmp, self.mode)
            os.replace(self.tmp, self.target)
        except BaseException:
            self._stream = None
            self.tmp.unlink(missing_ok=True)
            raise

    @staticmethod
    def _disconnect(rec: Any) -> bool:
        """Close ``rec`` (flush, footer) within `CLOSE_TIMEOUT_S`; False if it hangs
        (rerun's file writer never returns once a write has failed)."""
        done = threading.Event()

        def stop() -> None:
            try:
                rec.disconnect()
            finally:
                done.set()

        threading.Thread(target=stop, daemon=True).start()
        if done.wait(CLOSE_TIMEOUT_S):
            return True
        import atexit

        atexit.unregister(rr.rerun_shutdown)  # it would wait for the same writer at exit
        return False

    # ---------------------------------------------------------------------- logging

    def _time(self) -> None:
        self.rec.set_time("trial", sequence=self.trial + 1)
        self.rec.set_time("step", sequence=self.step)
        if self.continuous:
            self.rec.set_time("sim_time", duration=self.sim_time)

    def _centre(self, state: int) -> tuple[float, float]:
        r, c, _ = self.space.cell(state)
        return self.frame.centre(r, c)

    def _boxes(self, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, c = np.nonzero(mask)
        s = self.frame.cell_size
        return np.stack([c * s, r * s], 1).astype(float), np.full((r.size, 2), s)

    def _static_map(self) -> None:
        """An occupancy world: the map image itself (scaled to metres) and the wall polygons
        the robot drives in, instead of wall cells."""
        occ = self.world.occupancy
        assert occ is not None
        res = occ.resolution
        self.rec.log(
            E.MAP.path, rr.Transform3D(scale=[res, res, 1.0]), rr.Image(occ.pixels), static=True
        )
        strips = [np.asarray(ring.coords) for ring in _rings(occ.walls)]
        if strips:
            self.rec.log(
                E.WALLS.path,
                rr.LineStrips2D(strips, colors=[40, 40, 40], radii=res / 2),
                static=True,
            )
        if occ.door is not None:
            x0, y0, x1, y1 = occ.door.bounds
            self.rec.log(
                E.DOOR.path,
                rr.Boxes2D(mins=[[x0, y0]], sizes=[[x1 - x0, y1 - y0]], colors=[150, 150, 150]),
                static=True,
            )

    def _static_world(self) -> None:
        w, s = self.world, self.frame.cell_size
        # the scan's look, once: its points are sent bare (a team's: files.team_recording)
        if self.continuous and w.has_lidar and not w.robots:
            self.rec.log(
                E.SCAN.path,
                rr.Points2D.from_fields(radii=0.02, colors=[220, 40, 40]),
                static=True,
            )
        if self.continuous and w.table("estimator").kind == "particle":  # the cloud's look
            self.rec.log(
                E.PARTICLES.path,
                rr.Points2D.from_fields(radii=0.008, colors=[60, 90, 220]),
                static=True,
            )
        if self.continuous and w.has_lidar and w.table("knowledge").map == "unknown":
            rows, cols = w.shape  # the occupancy image one cell to the right of the map
            self.rec.log(
                E.OCCUPANCY.path,
                rr.Transform3D(translation=[(cols + 1) * s, 0.0, 0.0], scale=[s, s, 1.0]),
                static=True,
            )
        if w.occupancy is not None:
            self._static_map()
        else:
            mins, sizes = self._boxes(w.walls)
            self.rec.log(
                E.WALLS.path, rr.Boxes2D(mins=mins, sizes=sizes, colors=[40, 40, 40]), static=True
            )
        if w.doors and w.occupancy is None:
            mins, sizes = self._boxes(w.door_mask)
            self.rec.log(
                E.DOOR.path,
                rr.Boxes2D(mins=mins, sizes=sizes, colors=[150, 150, 150]),
                static=True,
            )
        for entity, label, cell, colour in (
            (E.START, "S", w.start, [31, 119, 180]),
            (E.KEY, "K", w.key, [212, 160, 23]),
            (E.GOAL, "G", w.goal, [44, 160, 44]),
        ):
            if cell is not None:
                self.rec.log(
                    entity.path,
                    rr.Boxes2D(
                        mins=[[cell[1] * s, cell[0] * s]],
                        sizes=[[s, s]],
                        colors=[colour],
                        labels=[label],
                    ),
                    static=True,
                )
        if w.occupancy is not None:
            return  # no grid lines over a map: its lattice may have millions of cells
        rows, cols = w.shape
        lines = [[[0, r * s], [cols * s, r * s]] for r in range(rows + 1)]
        lines += [[[c * s, 0], [c * s, rows * s]] for c in range(cols + 1)]
        self.rec.log(
            E.GRID_LINES.path,
            rr.LineStrips2D(lines, colors=[220, 220, 220], radii=0.01 * s),
            static=True,
        )

    def _colours(self, plane: np.ndarray) -> np.ndarray:
        """Colours of a plane of ``log10 U`` (`log10_field`); obstacles dark grey."""
        with np.errstate(invalid="ignore"):
            t = np.clip((plane - self.lo) / (self.hi - self.lo), 0, 1)
        x = t * (len(_RAMP) - 1)
        i = np.minimum(x.astype(int), len(_RAMP) - 2)
        f = (x - i)[..., None]
        rgb = _RAMP[i] * (1 - f) + _RAMP[i + 1] * f
        rgb[~np.isfinite(plane)] = (25, 25, 25)
        out: np.ndarray = rgb.astype(np.uint8)
        return out

    def log_field(self, field: np.ndarray | Potentials) -> None:
        """The field's images and surface, now (float64 or overflow-free potentials)."""
        planes = self.space.as_planes(log10_field(field))
        rows, cols = self.world.shape
        verts, colours, tris = [], [], []
        r, c = np.indices((rows, cols))
        vertex = np.arange(r.size).reshape(r.shape)  # mesh vertices, one per cell and plane
        quad = vertex[:-1, :-1].ravel()
        top = DECADES_ABOVE
        for k, plane in enumerate(planes):
            self.rec.log(E.FIELD_PLANES[k].path, rr.Image(self._colours(plane)))
            h = plane - self.lo
            h = np.clip(np.where(np.isfinite(plane), h, top), 0, top)
            base = k * vertex.size
            verts.append(np.stack([c.ravel() + k * (cols + 1), r.ravel(), h.ravel()], 1))
            colours.append(self._colours(plane).reshape(-1, 3))
            q = quad + base
            tris += [
                np.stack([q, q + 1, q + cols], 1),
                np.stack([q + 1, q + cols + 1, q + cols], 1),
            ]
        self.rec.log(
            E.SURFACE.path,
            rr.Mesh3D(
                vertex_positions=np.concatenate(verts).astype(np.float32),
                vertex_colors=np.concatenate(colours),
                triangle_indices=np.concatenate(tris),
            ),
        )
        self._since_field = 0

    def series(self, name: str, values: Any) -> None:
        """A per-trial series logged after the fact (``compare``'s grid run, say)."""
        for i, v in enumerate(values):
            self.rec.set_time("trial", sequence=i + 1)
            self.rec.log(E.stats_entity(name).path, rr.Scalars(float(v)))

    def event(self, text: str, level: str = "INFO") -> None:
        self.rec.log(E.EVENTS.path, rr.TextLog(text, level=level))

    # ------------------------------------------------------------- run callbacks

    def decision(
        self,
        state: int,
        planned: int,
        raised: bool,
        old: float | Potentials,
        new: float | Potentials,
        field: np.ndarray | Potentials,
        t: float = 0.0,
    ) -> None:
        """One planner decision (grid and continuous); ``t``: seconds into the trial."""
        self.step += 1
        xy = self._centre(planned)
        if self.continuous:
            self._waypoints.append((self.step, self.sim_time + t, *xy))
        else:
            self._buf.append((self.step, *xy))
            self._path.append(xy)
            if self.space.cell(planned)[2] > self.space.cell(state)[2]:
                self._later("key taken; the door opens")
        if raised:
            self._trial_events += 1
            if self._trial_events <= EVENTS_PER_TRIAL:
                r, c, k = self.space.cell(state)
                self._later(
                    f"local minimum filled at (row {r}, col {c}, has_key {k}): "
                    f"U {shown(old)} -> {shown(new)}",
                    t=t,
                )
            self._since_field += 1
            if self._since_field >= FIELD_EVERY:
                self.step_time(t)
                self.log_field(field)

    def discovered(
        self, known: np.ndarray, t: float = 0.0, believed: np.ndarray | None = None
    ) -> None:
        """Sensing made cells known, in a world the agent does not know (``known``: its
        ``(rows, cols)`` known cells), ``t`` seconds into the trial: the walls and doors it
        believes in (the known true ones, or ``believed``, ``(rows, cols)`` bool, when its
        sensor can be wrong: the robot's occupancy map), logged when one is new
        (`apf_robot.files.entities.DISCOVERED`)."""
        if believed is None:
            believed = known & self._opaque
        count = int(believed.sum())
        if count == self._believed:
            return
        self._believed = count
        self.step_time(t)
        mins, sizes = self._boxes(believed)
        self.rec.log(E.DISCOVERED.path, rr.Boxes2D(mins=mins, sizes=sizes, colors=[200, 120, 40]))

    def step_time(self, t: float = 0.0) -> None:
        """Set the timelines to now (``t`` seconds into the current trial)."""
        self._time()
        if self.continuous:
            self.rec.set_time("sim_time", duration=self.sim_time + t)

    def _later(self, text: str, level: str = "INFO", t: float = 0.0) -> None:
        # in-trial events are sent in one batch per trial: a log call each costs ~70 us
        self._events.append((self.step, self.sim_time + t, text, level))

    def pose(
        self,
        t: float,
        x: float,
        y: float,
        heading: float,
        estimate: tuple[float, float, float] | None = None,
    ) -> None:
        """A decimated robot pose, ``t`` seconds into the current trial; ``estimate`` is the
        ``(x, y, heading)`` the robot believed, when its sensing is noisy."""
        self._buf.append((self.sim_time + t, x, y, heading))
        self._path.append((x, y))
        if estimate is not None:  # time, x, y, heading, and its distance from the truth
            err = float(np.hypot(estimate[0] - x, estimate[1] - y))
            self._seen.append((self.sim_time + t, *estimate, err))
            self._seen_path.append(estimate[:2])

    def scan(self, scan: Scan, pose: tuple[float, float, float]) -> None:
        """A lidar scan (`apf_robot.robot.lidar.Scan`) from the true ``pose``: its
        finite returns, as world-frame points, sent with the trial's other columns; at most
        one scan per `SCAN_PERIOD_S` of the trial's clock is kept."""
        if scan.t + 1e-9 < self._next_scan:
            return
        self._next_scan = (math.floor(scan.t / SCAN_PERIOD_S + 1e-9) + 1) * SCAN_PERIOD_S
        self._scans.append((self.sim_time + scan.t, scan.points(*pose).astype(np.float32)))

    def particles(self, t: float, cloud: np.ndarray) -> None:
        """The particle filter's cloud ``(n, 2)`` (m) after an update, ``t`` seconds into
        the current trial; the first after each `SCAN_PERIOD_S` of the trial's clock
        is kept (as the scans)."""
        if t + 1e-9 < self._next_cloud:
            return
        self._next_cloud = (math.floor(t / SCAN_PERIOD_S + 1e-9) + 1) * SCAN_PERIOD_S
        self._clouds.append((self.sim_time + t, cloud.astype(np.float32)))

    def occupancy(self, t: float, probability: np.ndarray) -> None:
        """The robot's occupancy map ``(rows, cols)`` (occupied probabilities) after a scan
        ``t`` seconds into the trial: the first after each `SCAN_PERIOD_S` of the trial's
        clock is logged, as a grey image."""
        if t + 1e-9 < self._next_map:
            return
        self._next_map = (math.floor(t / SCAN_PERIOD_S + 1e-9) + 1) * SCAN_PERIOD_S
        self.step_time(t)
        grey = np.rint(255.0 * (1.0 - probability)).astype(np.uint8)
        self.rec.log(E.OCCUPANCY.path, rr.Image(grey, color_model="L"))

    def note(self, text: str, t: float = 0.0, kind: str | None = None) -> None:
        """An event ``t`` seconds into the current trial (key taken, collision, push,
        misreport, recovery, ...); the kinds that signal trouble are logged as warnings."""
        self._later(text, "WARN" if kind in WARN_KINDS else "INFO", t=t)

    def _send_points(self, path: str, trial: int, batch: list[tuple[float, np.ndarray]]) -> None:
        """One trial's point sets (scans or particle clouds), each ``(sim_time, (k, 2))``,
        sent as one column batch: a set of points per row, on the trial's timelines."""
        self.rec.send_columns(
            path,
            indexes=[
                rr.TimeColumn("trial", sequence=np.full(len(batch), trial)),
                rr.TimeColumn("sim_time", duration=[t for t, _ in batch]),
            ],
            columns=rr.Points2D.columns(
                positions=np.concatenate([p for _, p in batch]).reshape(-1, 2)
            ).partition([len(p) for _, p in batch]),
        )

    def _flush_positions(self) -> None:
        trial = self.trial + 1
        if self._events:
            ev, self._events = self._events, []
            idx = [
                rr.TimeColumn("trial", sequence=[trial] * len(ev)),
                rr.TimeColumn("step", sequence=[e[0] for e in ev]),
            ]
            if self.continuous:
                idx.append(rr.TimeColumn("sim_time", duration=[e[1] for e in ev]))
            self.rec.send_columns(
                E.EVENTS.path,
                indexes=idx,
                columns=rr.TextLog.columns(text=[e[2] for e in ev], level=[e[3] for e in ev]),
            )
        if self._waypoints:
            w = np.array(self._waypoints, dtype=float)
            self._waypoints = []
            self.rec.send_columns(
                E.WAYPOINT.path,
                indexes=[
                    rr.TimeColumn("trial", sequence=np.full(len(w), trial)),
                    rr.TimeColumn("step", sequence=w[:, 0].astype(np.int64)),
                    rr.TimeColumn("sim_time", duration=w[:, 1]),
                ],
                columns=rr.Points2D.columns(positions=w[:, 2:4]),
            )
        if self._seen:
            e = np.array(self._seen, dtype=float)
            self._seen = []
            self.rec.send_columns(
                E.ESTIMATE.path,
                indexes=[rr.TimeColumn("sim_time", duration=e[:, 0])],
                columns=rr.Points2D.columns(positions=e[:, 1:3]),
            )
            self.rec.send_columns(
                E.LOCALIZATION_ERROR.path,
                indexes=[rr.TimeColumn("sim_time", duration=e[:, 0])],
                columns=rr.Scalars.columns(scalars=e[:, 4]),
            )
        if self._scans:
            scans, self._scans = self._scans, []
            self._send_points(E.SCAN.path, trial, scans)
        if self._clouds:
            clouds, self._clouds = self._clouds, []
            self._send_points(E.PARTICLES.path, trial, clouds)
        if not self._buf:
            return
        a = np.array(self._buf, dtype=float)
        self._buf = []
        if self.continuous:
            idx = [rr.TimeColumn("sim_time", duration=a[:, 0])]
            self.rec.send_columns(
                E.AGENT.path, indexes=idx, columns=rr.Points2D.columns(positions=a[:, 1:3])
            )
            tips = 0.2 * np.stack([np.cos(a[:, 3]), np.sin(a[:, 3])], 1)
            self.rec.send_columns(
                E.HEADING.path,
                indexes=idx,
                columns=rr.Arrows2D.columns(origins=a[:, 1:3], vectors=tips),
            )
        else:
            idx = [rr.TimeColumn("step", sequence=a[:, 0].astype(np.int64))]
            self.rec.send_columns(
                E.AGENT.path, indexes=idx, columns=rr.Points2D.columns(positions=a[:, 1:3])
            )

    def trial_end(
        self,
        steps: int,
        outcome: str,
        collisions: int,
        raised: int,
        field: np.ndarray | Potentials,
        sim_time: float = 0.0,
        counts: dict[str, float] | None = None,
    ) -> None:
        """The end of a trial; ``counts`` (robot runs) are logged as per-trial series."""
        self._flush_positions()
        self.sim_time += sim_time
        self._time()
        self.rec.log(
            E.TRAJECTORY.path,
            rr.LineStrips2D([np.array(self._path, dtype=float)], radii=0.03 * self.frame.cell_size),
        )
        self._path = [self.frame.centre(*self.world.start)]
        if len(self._seen_path) > 1:
            self.rec.log(
                E.ESTIMATE_TRAJECTORY.path,
                rr.LineStrips2D(
                    [np.array(self._seen_path, dtype=float)],
                    radii=0.02 * self.frame.cell_size,
                    colors=[[230, 120, 30]],
                ),
            )
        self._seen_path = []
        self._next_scan = self._next_cloud = self._next_map = 0.0
        for name, value in (counts or {}).items():
            self.rec.log(E.stats_entity(name).path, rr.Scalars(float(value)))
        extra = (
            f", {self._trial_events - EVENTS_PER_TRIAL} more fills not listed"
            if self._trial_events > EVENTS_PER_TRIAL
            else ""
        )
        self.event(
            f"trial {self.trial + 1}: {outcome} after {steps} steps, "
            f"{collisions} collisions, {raised} local minima filled{extra}",
            "INFO" if outcome == "reached" else "WARN",
        )
        self.rec.log(E.stats_entity("steps").path, rr.Scalars(float(steps)))
        self.rec.log(E.stats_entity("collisions").path, rr.Scalars(float(collisions)))
        self.rec.log(E.stats_entity("raised").path, rr.Scalars(float(raised)))
        now, then = as_potentials(field), self._untouched
        changed = (now.mantissa != then.mantissa) | (now.exponent != then.exponent)
        self.rec.log(
            E.stats_entity("raised_states").path, rr.Scalars(float(np.count_nonzero(changed)))
        )
        self.log_field(field)
        self.trial += 1
        self._trial_events = 0


def _rings(geom: Any) -> list[Any]:
    """Every ring of a (multi)polygon, exterior and interiors."""
    out = []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        out += [poly.exterior, *poly.interiors]
    return out
