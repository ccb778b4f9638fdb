"""MCAP recordings of a mission: writing, reading back, salvaging (the only mcap importer).

One file per run, frame ``map``, log and publish times = simulation time [ns]. Foxglove's
well-known protobuf schemas (``foxglove-schemas-protobuf``) where one fits, JSON-schema channels
for robot_ipp's own records:

| topic            | schema                     | what                                              |
|------------------|----------------------------|---------------------------------------------------|
| /tf              | foxglove.FrameTransform    | map -> base_link, ``state_hz``                     |
| /robot/pose      | foxglove.PoseInFrame       | the base link's pose in map, ``state_hz``          |
| /cmd_vel         | robot_ipp.CmdVel (JSON)    | commanded v, omega and wheel speeds, ``state_hz``  |
| /map/scene       | foxglove.SceneUpdate       | walls, planned path, waypoints, access points (t=0)|
| /wifi/rss        | robot_ipp.RssSample (JSON) | one record per sample: t, x, y, distance, rss[]    |
| /wifi/samples    | foxglove.SceneUpdate       | one sphere per sample, coloured by the best RSS    |
| /wifi/rss_grid   | foxglove.Grid              | GP posterior: best_mean [dBm], std [dB]            |
| /log             | foxglove.Log               | mission events                                     |
| /mission/status  | robot_ipp.MissionStatus    | the outcome, once, at the end                      |

Metadata ``mission`` (configuration, seed, versions) is written first and ``result`` last;
attachments (world file, robot URDF, plan JSON) are written first, so a salvaged file has them.

Crash safety: the recorder writes ``NAME.mcap.part``, ends a chunk and flushes about once per
simulated second, and renames the file to ``NAME.mcap`` only when it is complete. ``recover``
copies everything up to the last complete chunk of a killed run into a valid file.
"""

from __future__ import annotations

import json
import os
import signal
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.TextPrimitive_pb2 import TextPrimitive
from foxglove_schemas_protobuf.Vector2_pb2 import Vector2
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.duration_pb2 import Duration
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import register_schema

from robot_ipp.errors import UserError, file_kind, no_file
from robot_ipp.files import is_stream, mode_of, replacing
from robot_ipp.sim.records import GridSnapshot, MissionResult, MissionSink, Sample
from robot_ipp.world import World

FRAME = "map"
ROBOT_FRAME = "base_link"
NS = 1_000_000_000
LOG_LEVELS = {"DEBUG": Log.DEBUG, "INFO": Log.INFO, "WARN": Log.WARNING, "ERROR": Log.ERROR, "FATAL": Log.FATAL}
TOPICS = ("/tf", "/robot/pose", "/cmd_vel", "/map/scene", "/wifi/rss", "/wifi/samples", "/wifi/rss_grid", "/log",
          "/mission/status")
RSS_RANGE = (-95.0, -30.0)
"""[dBm] the colour scale of /wifi/samples."""

JSON_SCHEMAS = {
    "/cmd_vel": ("robot_ipp.CmdVel", {
        "type": "object", "properties": {
            "t": {"type": "number", "description": "simulation time [s]"},
            "v": {"type": "number", "description": "commanded forward speed [m/s]"},
            "omega": {"type": "number", "description": "commanded turn rate [rad/s]"},
            "wheel_left": {"type": "number", "description": "left wheel speed [rad/s]"},
            "wheel_right": {"type": "number", "description": "right wheel speed [rad/s]"},
            "distance": {"type": "number", "description": "ground-truth distance travelled [m]"}}}),
    "/wifi/rss": ("robot_ipp.RssSample", {
        "type": "object", "properties": {
            "index": {"type": "integer"},
            "t": {"type": "number", "description": "simulation time [s]"},
            "x": {"type": "number", "description": "true position in map [m]"},
            "y": {"type": "number"},
            "distance": {"type": "number", "description": "ground-truth distance travelled [m]"},
            "rss": {"type": "array", "items": {"type": "number"}, "description": "reading per access point [dBm]"}}}),
    "/mission/status": ("robot_ipp.MissionStatus", {
        "type": "object", "properties": {
            "status": {"type": "string", "enum": ["completed", "failed", "interrupted"]},
            "reason": {"type": "string"}, "duration_s": {"type": "number"}, "distance_m": {"type": "number"},
            "odometry_m": {"type": "number"}, "n_samples": {"type": "integer"},
            "waypoints_reached": {"type": "integer"}, "n_waypoints": {"type": "integer"}}}),
}


def _ts(t: float) -> Timestamp:
    ns = int(round(t * NS))
    return Timestamp(seconds=ns // NS, nanos=ns % NS)


def _rgba(r, g, b, a=1.0) -> Color:
    return Color(r=float(r), g=float(g), b=float(b), a=float(a))


def rss_colour(rss: float) -> Color:
    """Blue (weak) -> red (strong) over RSS_RANGE."""
    u = float(np.clip((rss - RSS_RANGE[0]) / (RSS_RANGE[1] - RSS_RANGE[0]), 0.0, 1.0))
    return _rgba(u, 0.2 + 0.6 * (1 - abs(2 * u - 1)), 1 - u)


def part_path(out: str | Path) -> Path:
    """Where the recording of ``out`` is written until it is finished: beside the file a link
    ``out`` names, so that the finished file replaces that file, not the link."""
    out = Path(os.path.realpath(out))
    return out.with_name(out.name + ".part")


def check_no_part(out: str | Path) -> None:
    """One line if ``out``'s ``.part`` exists: a killed run's recording, salvageable, so a new run
    must not write over it; or if ``out`` is a device or a pipe, which the finished file, renamed
    over it, would replace."""
    if is_stream(out):
        raise UserError(f"cannot record to {out}: it is a device or a pipe, and a recording is written beside its "
                        "path and renamed over it; give the path of a file")
    part = part_path(out)
    if part.exists():
        raise UserError(f"{part} holds the unfinished recording of an earlier run; salvage it with "
                        f"`robot-ipp recover {part} -o FIXED.mcap`, or delete it, then run again")


class McapRecorder(MissionSink):
    """A ``MissionSink`` that writes the mission to ``out`` (via ``out.part``)."""

    def __init__(self, out: str | Path, metadata: dict[str, dict], attachments: dict[str, tuple[str, bytes]],
                 flush_every_s: float = 1.0, chunk_size: int = 256 * 1024):
        check_no_part(out)
        self.out = Path(out)
        self.part = part_path(self.out)
        self.part.parent.mkdir(parents=True, exist_ok=True)  # (beside a link's target: made there, not by the link)
        self._fh = open(self.part, "wb")
        mode = mode_of(self.part.with_suffix(""))  # a recording replaced keeps its mode
        if mode is not None:
            os.fchmod(self._fh.fileno(), mode)
        self.w = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self.w.start(profile="", library="robot_ipp")
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self.flush_every_s = flush_every_s
        self._next_flush = flush_every_s
        self.closed = self.moved = False
        for name, entries in metadata.items():
            self.w.add_metadata(name, {k: v if isinstance(v, str) else json.dumps(v) for k, v in entries.items()})
        for name, (media, data) in attachments.items():
            self.w.add_attachment(0, 0, name, media, data)
        self.w.flush()

    # -- channels
    def _channel(self, topic: str, proto=None) -> int:
        if topic not in self._channels:
            if proto is not None:
                sid = register_schema(self.w, proto)
                self._channels[topic] = self.w.register_channel(topic, "protobuf", sid)
            else:
                name, schema = JSON_SCHEMAS[topic]
                sid = self.w.register_schema(name, "jsonschema", json.dumps(schema).encode())
                self._channels[topic] = self.w.register_channel(topic, "json", sid)
            self._seq[topic] = 0
        return self._channels[topic]

    def _write(self, topic: str, t: float, msg) -> None:
        if isinstance(msg, dict):
            cid, data = self._channel(topic), json.dumps(msg).encode()
        else:
            cid, data = self._channel(topic, type(msg)), msg.SerializeToString()
        ns = int(round(t * NS))
        self.w.add_message(cid, log_time=ns, data=data, publish_time=ns, sequence=self._seq[topic])
        self._seq[topic] += 1

    # -- MissionSink
    def start(self, world: World, waypoints: np.ndarray, path: list[int]) -> None:
        self._write("/map/scene", 0.0, scene_update(world, waypoints))

    def state(self, t, pos, quat, yaw, cmd, wheels, distance) -> None:
        tr = Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2]))
        rot = Quaternion(x=float(quat[0]), y=float(quat[1]), z=float(quat[2]), w=float(quat[3]))
        self._write("/tf", t, FrameTransform(timestamp=_ts(t), parent_frame_id=FRAME, child_frame_id=ROBOT_FRAME,
                                             translation=tr, rotation=rot))
        self._write("/robot/pose", t, PoseInFrame(timestamp=_ts(t), frame_id=FRAME,
                                                  pose=Pose(position=tr, orientation=rot)))
        self._write("/cmd_vel", t, {"t": t, "v": cmd[0], "omega": cmd[1], "wheel_left": wheels[0],
                                    "wheel_right": wheels[1], "distance": distance})

    def sample(self, s: Sample) -> None:
        self._write("/wifi/rss", s.t, {"index": s.index, "t": s.t, "x": float(s.xy[0]), "y": float(s.xy[1]),
                                       "distance": s.distance, "rss": [float(v) for v in s.rss]})
        best = float(np.max(s.rss))
        ent = SceneEntity(timestamp=_ts(s.t), frame_id=FRAME, id=f"sample-{s.index}",
                          spheres=[SpherePrimitive(pose=Pose(position=Vector3(x=float(s.xy[0]), y=float(s.xy[1]), z=0.05),
                                                             orientation=Quaternion(w=1.0)),
                                                   size=Vector3(x=0.2, y=0.2, z=0.2), color=rss_colour(best))],
                          metadata=[])
        self._write("/wifi/samples", s.t, SceneUpdate(entities=[ent]))

    def grid(self, t: float, g: GridSnapshot) -> None:
        rows, cols = g.shape
        data = np.stack([g.best_mean, g.std], axis=-1).astype("<f4")  # (rows, cols, 2), row-major, y-major
        msg = Grid(timestamp=_ts(t), frame_id=FRAME,
                   pose=Pose(position=Vector3(x=g.origin[0], y=g.origin[1], z=0.0), orientation=Quaternion(w=1.0)),
                   column_count=cols, cell_size=Vector2(x=g.cell, y=g.cell), row_stride=cols * 8, cell_stride=8,
                   fields=[PackedElementField(name="best_mean", offset=0, type=PackedElementField.FLOAT32),
                           PackedElementField(name="std", offset=4, type=PackedElementField.FLOAT32)],
                   data=data.tobytes())
        self._write("/wifi/rss_grid", t, msg)

    def log(self, t: float, level: str, text: str) -> None:
        self._write("/log", t, Log(timestamp=_ts(t), level=LOG_LEVELS.get(level, Log.INFO), message=text, name="robot_ipp"))

    def tick(self, t: float) -> None:
        if t + 1e-9 >= self._next_flush:
            self.w.flush()
            self._next_flush = t + self.flush_every_s

    def finish(self, t: float, result: MissionResult) -> None:
        status = {"status": result.status, "reason": result.reason, "duration_s": result.duration_s,
                  "distance_m": result.distance_m, "odometry_m": result.odometry_m, "n_samples": len(result.samples),
                  "waypoints_reached": result.waypoints_reached, "n_waypoints": result.n_waypoints}
        self._write("/mission/status", t, status)
        self.w.add_metadata("result", {k: json.dumps(v) for k, v in
                                       {**status, "wall_s": result.wall_s, "real_time_factor": result.real_time_factor,
                                        "physics_steps": result.physics_steps}.items()})
        self.close()

    def close(self, move: bool = True) -> None:
        """Finish the file and move it into place (idempotent). ``move=False`` (the mission broke
        off): finish it but leave it at ``part``, so that a recording already at ``out`` is kept.
        SIGINT and SIGTERM wait until the file is finished and moved."""
        if self.closed:
            return
        self.closed = True
        masked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        try:
            self.w.finish()
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            if move:
                os.replace(self.part, self.part.with_suffix(""))  # the .part's target: out, or the file it links
                self.moved = True
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, masked)

    @property
    def where(self) -> Path:
        """Where the recording is now: ``out`` once moved, else ``part``."""
        return self.out if self.moved else self.part


def scene_update(world: World, waypoints: np.ndarray) -> SceneUpdate:
    boxes, kinds = world.floorplan.wall_boxes()
    q = Quaternion(w=1.0)
    cubes = [CubePrimitive(pose=Pose(position=Vector3(x=(b[0] + b[2]) / 2, y=(b[1] + b[3]) / 2, z=0.5), orientation=q),
                           size=Vector3(x=b[2] - b[0], y=b[3] - b[1], z=1.0),
                           color=_rgba(0.1, 0.1, 0.1, 0.9) if k == 2 else _rgba(0.5, 0.5, 0.5, 0.7))
             for b, k in zip(boxes.tolist(), kinds.tolist())]
    pts = [Point3(x=float(x), y=float(y), z=0.02) for x, y in waypoints]
    zero = Duration()
    ents = [
        SceneEntity(frame_id=FRAME, id="walls", cubes=cubes, frame_locked=True, lifetime=zero),
        SceneEntity(frame_id=FRAME, id="plan", frame_locked=True, lifetime=zero,
                    lines=[LinePrimitive(type=LinePrimitive.LINE_STRIP, pose=Pose(orientation=q), thickness=0.06,
                                         scale_invariant=False, points=pts, color=_rgba(0.1, 0.7, 0.2))]),
        SceneEntity(frame_id=FRAME, id="waypoints", frame_locked=True, lifetime=zero,
                    spheres=[SpherePrimitive(pose=Pose(position=Vector3(x=p.x, y=p.y, z=0.02), orientation=q),
                                             size=Vector3(x=0.15, y=0.15, z=0.15), color=_rgba(0.1, 0.7, 0.2))
                             for p in pts]),
        SceneEntity(frame_id=FRAME, id="access_points", frame_locked=True, lifetime=zero,
                    cylinders=[], spheres=[SpherePrimitive(pose=Pose(position=Vector3(x=float(x), y=float(y), z=1.0),
                                                                     orientation=q),
                                                           size=Vector3(x=0.4, y=0.4, z=0.4), color=_rgba(0.9, 0.5, 0.0))
                                           for x, y in world.access_points],
                    texts=[TextPrimitive(pose=Pose(position=Vector3(x=float(x), y=float(y), z=1.4), orientation=q),
                                         billboard=True, font_size=14, scale_invariant=True, text=f"AP{i}",
                                         color=_rgba(1, 1, 1))
                           for i, (x, y) in enumerate(world.access_points)]),
    ]
    return SceneUpdate(entities=ents)


# ------------------------------------------------------------------------------ reading


@dataclass
class RunLog:
    """What a recording holds, decoded."""

    path: Path
    metadata: dict[str, dict]
    attachments: dict[str, bytes]
    topics: dict[str, int]
    """message count per topic."""
    start_ns: int
    end_ns: int
    samples_t: np.ndarray
    samples_xy: np.ndarray
    samples_distance: np.ndarray
    samples_rss: np.ndarray
    pose_t: np.ndarray
    pose_xy: np.ndarray
    status: dict = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / NS

    def attachment_json(self, name: str) -> dict:
        if name not in self.attachments:
            raise UserError(f"{self.path}: the recording has no attachment '{name}'")
        try:
            return json.loads(self.attachments[name])
        except (ValueError, UnicodeDecodeError):
            raise UserError(f"{self.path}: its attachment '{name}' is not valid JSON") from None


def _unreadable(path: Path, e: Exception) -> UserError:
    mcap = file_kind(path) == "an MCAP recording"
    hint = (f"; salvage it with: robot-ipp recover {path} -o FIXED.mcap" if path.name.endswith(".part")
            else f"; if it was cut short, salvage it with: robot-ipp recover {path} -o FIXED.mcap" if mcap else "")
    return UserError(f"{path} is not a readable MCAP recording ({type(e).__name__}: {e}){hint}")


def _damaged_attachment(fh, reader) -> str | None:
    """The name of the first attachment whose bytes fail their CRC, or None. (The mcap reader
    checks the chunks' CRCs, not the attachments': it skips those.) An attachment record is
    opcode (1 byte), length (8), its fields, then the CRC-32 of the fields (4); a CRC of 0 means
    none was written."""
    import zlib

    summary = reader.get_summary()
    for idx in summary.attachment_indexes if summary is not None else ():
        fh.seek(idx.offset)
        raw = fh.read(idx.length)
        crc = int.from_bytes(raw[-4:], "little")
        if crc and zlib.crc32(raw[9:-4]) != crc:
            return idx.name
    return None


def read_run(path: str | Path) -> RunLog:
    """Read a complete recording (one-line UserError if it is missing or damaged)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(no_file(path, "recording"))
    meta: dict[str, dict] = {}
    att: dict[str, bytes] = {}
    topics: dict[str, int] = {}
    rss, pose_t, pose_xy = [], [], []
    status: dict = {}
    t_min, t_max = None, None
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh, validate_crcs=True)
            for m in reader.iter_metadata():
                meta[m.name] = dict(m.metadata)
            for a in reader.iter_attachments():
                att[a.name] = bytes(a.data)
            damaged = _damaged_attachment(fh, reader)
            for _, ch, msg in reader.iter_messages():
                topics[ch.topic] = topics.get(ch.topic, 0) + 1
                t_min = msg.log_time if t_min is None else min(t_min, msg.log_time)
                t_max = msg.log_time if t_max is None else max(t_max, msg.log_time)
                if ch.topic == "/wifi/rss":
                    rss.append(json.loads(msg.data))
                elif ch.topic == "/robot/pose":
                    p = PoseInFrame.FromString(msg.data)
                    pose_t.append(msg.log_time / NS)
                    pose_xy.append((p.pose.position.x, p.pose.position.y))
                elif ch.topic == "/mission/status":
                    status = json.loads(msg.data)
    except Exception as e:  # noqa: BLE001 -- a damaged file breaks the parser or the decompressor in many ways
        raise _unreadable(path, e) from None
    if damaged is not None:
        raise UserError(f"{path}: its attachment '{damaged}' is damaged (its bytes do not match their CRC); "
                        "the plan, world or robot it holds cannot be trusted")
    if not topics:
        raise UserError(f"{path} holds no messages; is it a robot-ipp recording?")
    try:  # the samples as arrays: every record with t, x, y, distance and one finite reading per AP
        k = len(rss[0]["rss"]) if rss else 0
        t, xy, dist = (np.array([r["t"] for r in rss], dtype=float),
                       np.array([(r["x"], r["y"]) for r in rss], dtype=float).reshape(-1, 2),
                       np.array([r["distance"] for r in rss], dtype=float))
        readings = np.array([r["rss"] for r in rss], dtype=float).reshape(len(rss), k)
        if not (np.isfinite(t).all() and np.isfinite(xy).all() and np.isfinite(readings).all()):
            raise ValueError("a sample that is not a finite number")
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise UserError(f"{path}: its /wifi/rss samples are malformed ({type(e).__name__}: {e})") from None
    if not isinstance(status, dict):
        raise UserError(f"{path}: its /mission/status message is not a JSON object")
    return RunLog(path, meta, att, topics, t_min or 0, t_max or 0, t, xy, dist, readings,
                  np.array(pose_t), np.array(pose_xy).reshape(-1, 2), status)


def recover(broken: str | Path, out: str | Path) -> dict:
    """Copy every record of a killed recording up to its last complete chunk into a valid file.

    Returns counts {"messages", "attachments", "metadata", "channels", "complete"}; "complete"
    is True when the input was itself a finished file.
    """
    broken, out = Path(broken), Path(out)
    if not broken.is_file():
        raise UserError(no_file(broken, "recording"))
    if broken.resolve() == out.resolve():
        raise UserError("recover writes a new file: give -o a different path")
    counts = {"messages": 0, "attachments": 0, "metadata": 0, "channels": 0, "complete": False}
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    with replacing(out, "wb") as dst, open(broken, "rb") as src:
        w = Writer(dst, compression=CompressionType.ZSTD)
        w.start(profile="", library="robot_ipp recover")
        try:
            for rec in StreamReader(src, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    if rec.id not in schema_ids:
                        schema_ids[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel):
                    if rec.id not in channel_ids:
                        channel_ids[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                                 schema_ids.get(rec.schema_id, 0), rec.metadata)
                        counts["channels"] += 1
                elif isinstance(rec, Message):
                    w.add_message(channel_ids[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                    counts["messages"] += 1
                elif isinstance(rec, Attachment):
                    w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
                    counts["attachments"] += 1
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, rec.metadata)
                    counts["metadata"] += 1
            counts["complete"] = True
        except OSError:  # writing the copy failed (a full disk), or reading the input: no damaged tail
            raise
        except Exception:  # noqa: BLE001 -- the truncated or damaged tail breaks the parser in many ways
            pass  # everything before it is kept
        w.finish()
        if counts["messages"] == 0:  # a file of no messages is no recording to inspect or validate (raised here,
            # within replacing: the temporary file goes, and whatever was at out stays)
            raise UserError(f"nothing to salvage in {broken}: no message before the damage (not an MCAP file, or "
                            "killed before its first chunk)")
    return counts
