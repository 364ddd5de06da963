"""Episode recordings for the Rerun viewer: one ``.rrd`` file (+ a JSON sidecar) per episode.

:class:`EpisodeRecorder` is fed the tensordicts of one episode, ``start(td)`` after the reset
(optional: the first ``step`` starts it from the td's root), ``step(td)`` after every
``env.step`` and ``finish(result)`` at the end (``result`` = :meth:`rmpl.rollout.EpisodeStats.result`).
Everything drawn is a function of those tensordicts plus the task's static geometry, so the
recorder never reads the physics state at the wrong time and never changes it: link poses come
from Pinocchio forward kinematics of the logged ``q`` (the same URDF MuJoCo simulates, so they
equal MuJoCo's ``xpos``/``xquat``), the robot's shapes from MuJoCo's compiled collision geoms
(the URDF's collision STL meshes, and the hand and finger geoms MuJoCo fuses into
``panda_link7``), logged once as static data.

Time line ``step`` (and ``time`` = step * control_dt): step 0 is the reset state and step k the
state after k env steps. The reward of transition k-1 -> k is logged at k; the policy residual
and the RMP accelerations that produced it are logged at k-1, anchored at the end effector of
state k-1 (what the controller commanded in that state).

Entity tree::

    world                               z up
    world/robot/<link>                  Transform3D per step (Pinocchio FK of q)
    world/robot/<link>/<geom>           static Mesh3D | Boxes3D in the link frame
    world/obstacles/<i>_<shape>         Boxes3D | Ellipsoids3D | Cylinders3D (half extents),
                                        translation per step when obstacles move
    world/goal, world/goal/radius       goal point and its goal_radius sphere
    world/ee, world/ee/path             end-effector point per step, path so far
    world/rmp/<leaf>                    arrows  J(q) qdd_leaf * arrow_scale  at the end effector
                                        (J: Pinocchio Jacobian of ``panda_hand_tcp``, world-aligned)
    world/collision                     the contact point (red), logged at the colliding step
    camera/rgb, camera/reconstruction   the "pixels" observation; the VAE's decoding of z
    camera/latent                       z as a bar chart
    reward/{collide,goal,dist,ctrl,total,return}, metrics/dist      scalars
    rmp/<leaf>, action/residual         7-D joint-space series
    outcome, events                     TextDocument (markdown table of ``result``), TextLog

The task-space arrow of a joint-space acceleration uses ``x_dd = J(q) q_dd`` (the ``J_dot q_dot``
term is a property of the motion, not of the leaf, and is left out of every arrow alike).
"""

from __future__ import annotations

import copy
import json
import math
import time
from pathlib import Path

import numpy as np

RMP_LEAVES = ("qdd", "reactive", "baseline", "joint_limit")
LEAF_COLORS = {
    "qdd": (240, 240, 240),
    "reactive": (255, 140, 0),
    "baseline": (40, 200, 80),
    "joint_limit": (220, 40, 220),
}
REWARD_TERMS = {"collide": "r_collide", "goal": "r_goal", "dist": "r_dist"}
# Roughly the dominant colour of each obstacle texture (rmpl.env.scene).
SHAPE_COLORS = {"cuboid": (40, 90, 230), "sphere": (240, 210, 30), "cylinder": (140, 50, 180)}
ROBOT_COLOR = (225, 225, 232)
JOINT_LABELS = [f"j{i}" for i in range(1, 8)]


def _np(x) -> np.ndarray:
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x)


def _get(td, key):
    """``td.get(key)`` or None (nested tuple keys; never raises)."""
    try:
        return td.get(key, None)
    except (KeyError, AttributeError):
        return None


def _plain(v):
    """JSON-safe version of a result value."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if hasattr(v, "item") and getattr(v, "size", 1) == 1:
        v = v.item()
    if isinstance(v, bool | int | str) or v is None:
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    return str(v)


def sidecar_path(rrd: Path) -> Path:
    """The JSON sidecar next to a recording: ``ep.rrd`` -> ``ep.json``."""
    return Path(rrd).with_suffix(".json")


def _vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area-weighted per-vertex normals of a triangle mesh."""
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    out = np.zeros_like(v)
    for k in range(3):
        np.add.at(out, f[:, k], n)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


def robot_geoms(base_env) -> list[dict]:
    """The robot's collision geoms from the compiled MuJoCo model, each in its link's frame.

    Entries: ``link`` (URDF link name), ``name``, ``kind`` ("mesh" | "box"), ``pos`` (3),
    ``quat_xyzw`` (4), and ``vertices``/``faces`` (mesh) or ``half_size`` (box).
    """
    m = base_env.physics.model
    task = base_env.task
    out = []
    for g in task._robot_geom_ids:
        g = int(g)
        body = m.id2name(int(m.geom_bodyid[g]), "body")
        link = body.split("/")[-1]
        w, x, y, z = (float(c) for c in m.geom_quat[g])
        e = {
            "link": link,
            "name": m.id2name(g, "geom").split("/")[-1],
            "pos": np.array(m.geom_pos[g], dtype=np.float32),
            "quat_xyzw": np.array([x, y, z, w], dtype=np.float32),
        }
        gtype = int(m.geom_type[g])
        if gtype == 7:  # mjGEOM_MESH
            mid = int(m.geom_dataid[g])
            va, vn = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
            fa, fn = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
            e.update(
                kind="mesh",
                vertices=np.array(m.mesh_vert[va : va + vn], dtype=np.float32),
                faces=np.array(m.mesh_face[fa : fa + fn], dtype=np.uint32),
            )
        elif gtype == 6:  # mjGEOM_BOX
            e.update(kind="box", half_size=np.array(m.geom_size[g], dtype=np.float32))
        else:
            continue
        out.append(e)
    return out


def make_blueprint(vision: bool):
    """Viewer layout: 3-D scene | camera images (+ latent) | reward and RMP plots, outcome."""
    import rerun.blueprint as rrb

    images = [rrb.Spatial2DView(origin="camera/rgb", name="camera")]
    if vision:
        images += [
            rrb.Spatial2DView(origin="camera/reconstruction", name="VAE reconstruction"),
            rrb.BarChartView(origin="camera/latent", name="latent z"),
        ]
    terms = [f"reward/{k}" for k in (*REWARD_TERMS, "ctrl", "total")]
    rewards = rrb.Tabs(
        rrb.TimeSeriesView(origin="reward", contents=terms, name="reward terms"),
        rrb.TimeSeriesView(origin="reward", contents=["reward/return"], name="return"),
        rrb.TimeSeriesView(origin="metrics", name="distance to goal"),
    )
    rmp = rrb.Tabs(
        *(
            rrb.TimeSeriesView(origin=f"rmp/{leaf}", name=f"RMP {leaf} (rad/s²)")
            for leaf in RMP_LEAVES
        ),
        rrb.TimeSeriesView(origin="rmp/baseline_task", name="RMP baseline_task (m/s²)"),
        rrb.TimeSeriesView(origin="action", name="policy residual a"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="scene"),
            rrb.Vertical(*images),
            rrb.Vertical(
                rewards,
                rmp,
                rrb.Tabs(
                    rrb.TextDocumentView(origin="outcome", name="outcome"),
                    rrb.TextLogView(origin="events", name="events"),
                ),
                row_shares=[2, 2, 1.3],
            ),
            column_shares=[3, 1.2, 2],
        ),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )


class EpisodeRecorder:
    """Writes one episode to ``path`` (``.rrd``) and its result to the sidecar ``path.json``.

    ``base_env``: the :class:`rmpl.env.ReachAvoidEnv` (or any env wrapping it). ``vae``: a
    :class:`rmpl.vision.vae.BetaVAE` to draw its reconstruction of z (``("next", "z")`` when the
    stack has an encoder, else the VAE's mean of the pixels). A private ``RecordingStream`` is
    used (never the global one), so recorders are safe inside training and may coexist; the
    VAE is never switched to eval mode nor run in training mode (a deep copy in eval mode is used
    when it is training), and neither the env's physics nor any RNG is touched.

    ``arrow_scale`` (s^2): an RMP arrow is ``J qdd_leaf * arrow_scale`` metres long.
    ``flush_every``: per-step data are queued and sent as Rerun columns every ``flush_every``
    steps and at :meth:`finish` (one ``send_columns`` per entity: ~0.5 ms per step in all,
    camera image included, against ~2-3 ms for an env step). ``meta`` goes into the sidecar.

    ``start`` may be skipped: the first ``step`` then starts from the td's root (the reset
    state), so ``rmpl.rollout.run_episode(..., on_step=rec.step)`` followed by
    ``rec.finish(result)`` records a whole episode.
    """

    def __init__(
        self,
        path: str | Path,
        base_env,
        *,
        vae=None,
        application_id: str = "rmpl",
        arrow_scale: float = 0.1,
        meta: dict | None = None,
        flush_every: int = 50,
    ):
        from rmpl.rollout import base_env_of

        self.path = Path(path)
        self.base = base_env_of(base_env)
        self.vae = vae
        self.application_id = application_id
        self.arrow_scale = float(arrow_scale)
        self.meta = dict(meta or {})
        self.rec = None
        self.t = 0
        self.ret = 0.0
        self.path_pts: list[np.ndarray] = []
        self.collision_logged = False
        self.finished = False
        self._vae_eval = None
        self.flush_every = max(int(flush_every), 1)
        self._cols: dict[str, tuple] = {}

    # ------------------------------------------------------------------ helpers
    def _kin(self):
        import pinocchio as pin

        from rmpl import robot

        self._pin = pin
        self._model = robot.pinocchio_model()
        self._data = self._model.createData()
        self._ee_fid = robot.ee_frame_id()
        links = sorted({g["link"] for g in self._geoms})
        self._link_fids = {ln: self._model.getFrameId(ln) for ln in links}

    def _set_time(self, t: int) -> None:
        self.rec.set_time("step", sequence=int(t))
        self.rec.set_time("time", duration=float(t) * self.base.task.cfg.control_dt)

    def _buf(self, entity: str, arch, t: int, **fields) -> None:
        """Queue one row of ``arch`` fields for ``entity`` at step ``t`` (sent by :meth:`_flush`)."""
        steps, cols = self._cols.setdefault(entity, (arch, [], {}))[1:]
        steps.append(int(t))
        for k, v in fields.items():
            cols.setdefault(k, []).append(v)

    def _flush(self) -> None:
        """Send the queued rows as columns (one ``send_columns`` per entity)."""
        import rerun as rr

        dt = self.base.task.cfg.control_dt
        for entity, (arch, steps, cols) in self._cols.items():
            if not steps:
                continue
            s = np.asarray(steps, dtype=np.int64)
            idx = [rr.TimeColumn("step", sequence=s), rr.TimeColumn("time", duration=s * dt)]
            if arch is rr.LineStrips3D:
                columns = arch.columns(strips=cols["strips"]).partition([1] * len(s))
            else:
                columns = arch.columns(**{k: np.asarray(v) for k, v in cols.items()})
            self.rec.send_columns(entity, indexes=idx, columns=columns)
            steps.clear()
            for v in cols.values():
                v.clear()

    def _vae_model(self):
        if self._vae_eval is None:
            v = self.vae
            # never flip the caller's module to eval, nor update its BatchNorm statistics
            self._vae_eval = copy.deepcopy(v).cpu().eval() if v.training else v
        return self._vae_eval

    # ------------------------------------------------------------------ static scene
    def start(self, td) -> None:
        """Open the file and log the static scene and state 0 (``td``: the reset tensordict)."""
        import rerun as rr

        if self.rec is not None:
            raise RuntimeError("EpisodeRecorder.start called twice; use one recorder per episode")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rec = rr.RecordingStream(self.application_id)
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.save(self.path, default_blueprint=make_blueprint(self.vae is not None))
        rec.send_recording_name(self.path.stem)
        self._geoms = robot_geoms(self.base)
        self._kin()
        task = self.base.task
        S = rr.components.FillMode.Solid
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for g in self._geoms:
            ent = f"world/robot/{g['link']}/{g['name']}"
            rec.log(
                ent,
                rr.Transform3D(translation=g["pos"], quaternion=rr.Quaternion(xyzw=g["quat_xyzw"])),
                static=True,
            )
            if g["kind"] == "mesh":
                shape = rr.Mesh3D(
                    vertex_positions=g["vertices"],
                    triangle_indices=g["faces"],
                    vertex_normals=_vertex_normals(g["vertices"], g["faces"].astype(np.int64)),
                    albedo_factor=ROBOT_COLOR,
                )
            else:
                shape = rr.Boxes3D(half_sizes=[g["half_size"]], colors=[ROBOT_COLOR], fill_mode=S)
            rec.log(ent, shape, static=True)
        self._obstacles = task.active_obstacles
        self._moving = task.cfg.obstacle_motion != "none"
        for i, (shape, pos, he) in enumerate(self._obstacles):
            ent, col = f"world/obstacles/{i}_{shape}", SHAPE_COLORS.get(shape, (200, 60, 60))
            if shape == "cuboid":
                arch = rr.Boxes3D(half_sizes=[he], colors=[col], fill_mode=S)
            elif shape == "sphere":
                arch = rr.Ellipsoids3D(half_sizes=[he], colors=[col], fill_mode=S)
            else:
                arch = rr.Cylinders3D(lengths=[2 * he[2]], radii=[he[0]], colors=[col], fill_mode=S)
            rec.log(ent, arch, static=True)
            if not self._moving:
                rec.log(ent, rr.Transform3D(translation=pos), static=True)
        goal = _np(td["goal_pos"]).astype(np.float32)
        rad = float(task.cfg.goal_radius)
        rec.log("world/goal", rr.Points3D([goal], radii=[0.01], colors=[(255, 0, 0)]), static=True)
        rec.log(
            "world/goal/radius",
            rr.Ellipsoids3D(centers=[goal], half_sizes=[[rad] * 3], colors=[(255, 60, 60, 90)]),
            static=True,
        )
        rec.log(
            "world/ee", rr.Points3D.from_fields(radii=[0.012], colors=[(0, 160, 255)]), static=True
        )
        rec.log(
            "world/ee/path",
            rr.LineStrips3D.from_fields(radii=[0.004], colors=[(0, 160, 255)]),
            static=True,
        )
        for leaf in RMP_LEAVES:
            rec.log(
                f"world/rmp/{leaf}",
                rr.Arrows3D.from_fields(colors=[LEAF_COLORS[leaf]], labels=[leaf], radii=[0.004]),
                static=True,
            )
        for name, key in (*REWARD_TERMS.items(), ("ctrl", "r_ctrl")):
            rec.log(f"reward/{name}", rr.SeriesLines(names=[key]), static=True)
        rec.log("reward/total", rr.SeriesLines(names=["reward"]), static=True)
        rec.log("reward/return", rr.SeriesLines(names=["return"], widths=[2.0]), static=True)
        for leaf in RMP_LEAVES:
            names = [f"{leaf} {j}" for j in JOINT_LABELS]
            rec.log(f"rmp/{leaf}", rr.SeriesLines(names=names), static=True)
        names = [f"a {j}" for j in JOINT_LABELS]
        rec.log("action/residual", rr.SeriesLines(names=names), static=True)
        rec.log("rmp/baseline_task", rr.SeriesLines(names=["x", "y", "z"]), static=True)
        rec.log("metrics/dist", rr.SeriesLines(names=["||x - x_g||"]), static=True)
        self.rec.log(
            "events",
            rr.TextLog(
                f"episode start: goal {np.round(goal, 3).tolist()}, "
                f"{len(self._obstacles)} obstacle(s) {[o[0] for o in self._obstacles]}",
                level=rr.TextLogLevel.INFO,
            ),
        )
        self.t = 0
        self._set_time(0)
        self._log_state(td, 0)
        self._flush()

    # ------------------------------------------------------------------ per step
    def _log_state(self, obs, t: int) -> None:
        """Link poses, end effector, moving obstacles and camera of one observation."""
        import rerun as rr

        rec, pin = self.rec, self._pin
        q = _np(obs["q"]).astype(np.float64).reshape(7)
        pin.framesForwardKinematics(self._model, self._data, q)
        for ln, fid in self._link_fids.items():
            M = self._data.oMf[fid]
            quat = pin.Quaternion(M.rotation).coeffs()  # x, y, z, w
            self._buf(
                f"world/robot/{ln}", rr.Transform3D, t,
                translation=M.translation.copy(), quaternion=np.array(quat),
            )  # fmt: skip
        ee = _np(obs["ee_pos"]).astype(np.float32).reshape(3)
        self.path_pts.append(ee)
        self._buf("world/ee", rr.Points3D, t, positions=ee)
        self._buf("world/ee/path", rr.LineStrips3D, t, strips=np.asarray(self.path_pts))
        if self._moving:
            ob = _get(obs, "obstacles")
            if ob is not None:
                ob = _np(ob).reshape(-1, 10)
                for i, (shape, _, _) in enumerate(self._obstacles):
                    self._buf(
                        f"world/obstacles/{i}_{shape}", rr.Transform3D, t, translation=ob[i, 1:4]
                    )
        pix = _get(obs, "pixels")
        if pix is not None:
            rec.log("camera/rgb", rr.Image(_np(pix)))
            if self.vae is not None:
                self._log_latent(obs, pix)

    def _log_latent(self, obs, pix) -> None:
        import rerun as rr
        import torch

        vae = self._vae_model()
        dev = next(vae.parameters()).device  # the VAE may live on cuda (device=cuda)
        with torch.no_grad():
            z = _get(obs, "z")
            if z is None:
                z = vae.encode(torch.as_tensor(_np(pix)).unsqueeze(0).to(dev))[0]
            z = torch.as_tensor(_np(z), dtype=torch.float32).reshape(1, -1)
            img = vae.decode(z.to(dev))[0].permute(1, 2, 0).clamp(0, 1).mul(255).round().byte()
            img = img.cpu().numpy()
        self.rec.log("camera/reconstruction", rr.Image(img))
        self.rec.log("camera/latent", rr.BarChart(z[0].numpy()))

    def _log_rmp(self, td, q: np.ndarray, ee: np.ndarray, t: int) -> None:
        """Arrows of the RMP leaves at the end effector of the state they were computed in."""
        import rerun as rr

        # ("next", "rmp"): the leaves of this transition (the root's "rmp" is the previous one's)
        rmp = _get(td, ("next", "rmp"))
        if rmp is None:
            return
        pin = self._pin
        J = pin.computeFrameJacobian(
            self._model, self._data, q, self._ee_fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )[:3]
        for leaf in RMP_LEAVES:
            v = _get(rmp, leaf)
            if v is None:
                continue
            v = _np(v).astype(np.float64).reshape(7)
            self._buf(f"rmp/{leaf}", rr.Scalars, t, scalars=v)
            self._buf(
                f"world/rmp/{leaf}", rr.Arrows3D, t, origins=ee, vectors=(J @ v) * self.arrow_scale
            )
        bt = _get(rmp, "baseline_task")
        if bt is not None:
            self._buf(
                "rmp/baseline_task", rr.Scalars, t, scalars=_np(bt).astype(np.float64).reshape(3)
            )

    def step(self, td) -> None:
        """Log one transition (``td`` as returned by ``env.step``: root = state t, "next" = t+1)."""
        import rerun as rr

        if self.rec is None:
            self.start(td)
        if self.finished:
            raise RuntimeError("EpisodeRecorder.step after finish")
        rec = self.rec
        # transition t -> t+1: what was commanded at t
        q_prev = _np(td["q"]).astype(np.float64).reshape(7)
        ee_prev = _np(td["ee_pos"]).astype(np.float32).reshape(3)
        t = self.t
        a = _get(td, "action")
        if a is not None:
            self._buf(
                "action/residual", rr.Scalars, t, scalars=_np(a).astype(np.float64).reshape(-1)
            )
        self._log_rmp(td, q_prev, ee_prev, t)
        # state t+1 and the reward of reaching it
        self.t = t = t + 1
        nxt = td["next"]
        info = nxt["info"]
        for name, key in REWARD_TERMS.items():
            self._buf(f"reward/{name}", rr.Scalars, t, scalars=float(info[key]))
        r_ctrl = _get(nxt, "r_ctrl")
        if r_ctrl is not None:
            self._buf("reward/ctrl", rr.Scalars, t, scalars=float(r_ctrl))
        r = float(nxt["reward"])
        self.ret += r
        self._buf("reward/total", rr.Scalars, t, scalars=r)
        self._buf("reward/return", rr.Scalars, t, scalars=self.ret)
        self._buf("metrics/dist", rr.Scalars, t, scalars=float(info["dist"]))
        self._set_time(t)
        self._log_state(nxt, t)
        if t % self.flush_every == 0:
            self._flush()
        if bool(info["collided"]) and not self.collision_logged:
            self.collision_logged = True
            p = np.asarray(self.base.task.collision_point, dtype=np.float32)
            body = self.base.body_name(int(info["collision_body"]))
            rec.log(
                "world/collision",
                rr.Points3D([p], radii=[0.02], colors=[(255, 0, 0)], labels=[body or "contact"]),
            )
            rec.log(
                "events",
                rr.TextLog(
                    f"collision of {body} at {np.round(p, 3).tolist()}", level=rr.TextLogLevel.WARN
                ),
            )

    # ------------------------------------------------------------------ end
    def finish(self, result: dict | None = None) -> Path:
        """Log the outcome, close the file and write the JSON sidecar; returns the ``.rrd`` path."""
        import rerun as rr

        if self.rec is None:
            raise RuntimeError("EpisodeRecorder.finish before any start/step")
        if self.finished:
            return self.path
        result = _plain(dict(result or {}))
        rec = self.rec
        self._flush()
        self._set_time(self.t)
        rows = "\n".join(f"| {k} | {v} |" for k, v in result.items())
        outcome = result.get("outcome", "?")
        rec.log(
            "outcome",
            rr.TextDocument(
                f"# {outcome}\n\n| metric | value |\n|---|---|\n{rows}\n",
                media_type=rr.MediaType.MARKDOWN,
            ),
            static=True,
        )
        level = rr.TextLogLevel.INFO if outcome == "success" else rr.TextLogLevel.WARN
        rec.log("events", rr.TextLog(f"episode end after {self.t} steps: {outcome}", level=level))
        rec.flush()
        rec.disconnect()
        self.finished = True
        side = {
            "rrd": self.path.name,
            "steps": self.t,
            "return": self.ret,
            "created": time.time(),
            "result": result,
            "meta": _plain(self.meta),
        }
        tmp = sidecar_path(self.path).with_suffix(".json.tmp")
        tmp.write_text(json.dumps(side, indent=1))
        tmp.replace(sidecar_path(self.path))
        return self.path


# ---------------------------------------------------------------------- reading back
def read_rrd(path: str | Path, timeline: str = "step") -> dict[str, dict[str, list]]:
    """The data of a recording, with Rerun's own reader (``rerun.chunk.RrdReader``).

    Returns ``{entity_path: {component: [(t, value), ...]}}`` with ``t`` the ``timeline`` index
    (None for static data), rows sorted by ``t``; values as Arrow gives them (Python lists).
    """
    from rerun.chunk import RrdReader

    out: dict[str, dict[str, list]] = {}
    store = RrdReader(str(path)).stream().collect()
    for ch in store.stream():
        rb = ch.to_record_batch()
        ent = ch.entity_path
        names = rb.schema.names
        t = (
            rb.column(names.index(timeline)).to_pylist()
            if timeline in names
            else [None] * rb.num_rows
        )
        for i, name in enumerate(names):
            md = rb.schema.field(i).metadata or {}
            if md.get(b"rerun:kind") != b"data":
                continue
            vals = rb.column(i).to_pylist()
            out.setdefault(ent, {}).setdefault(name, []).extend(zip(t, vals))
    for comps in out.values():
        for rows in comps.values():
            rows.sort(key=lambda r: -1 if r[0] is None else r[0])
    return out
