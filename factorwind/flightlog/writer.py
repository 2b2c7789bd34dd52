"""Write flight logs (format v1): per sample, batched per topic, or a whole Flight.

Output is atomic: :class:`FlightWriter` writes to a hidden temporary file in
the destination folder and renames it into place only when the ``with`` block
ends cleanly; on an exception the temporary file is deleted, so a half-written
flight log never exists under the destination name.  Messages go to the file
as they are written (buffered one MCAP chunk, about 1 MiB, at a time).

Two encodings (``encoding=``): ``"json"`` writes format v1, every topic as
JSON with Python's shortest round-trip ``repr`` of each number; ``"compact"``
writes format v2, ``/imu``, ``/pose`` and ``/esc`` as protobuf messages of
raw doubles (:mod:`~factorwind.flightlog.protobuf`) and the other topics as
JSON.  Either way reading a file back gives bit-identical float64 arrays.
:func:`write_flight` without ``encoding`` uses :func:`default_encoding`'s
(``"json"`` unless a caller such as a CLI verb set another).  Every sample is checked before
it is written: an unknown topic or field, a wrong shape, NaN or inf, or a
``t_ns`` that does not increase raises :class:`~factorwind.errors.FlightLogError`
naming the topic and the sample index (0-based, counted per topic).
"""

from __future__ import annotations

import contextlib
import contextvars
import json
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType

import numpy as np
from mcap.writer import CompressionType, Writer

from factorwind.errors import FlightLogError
from factorwind.flightlog import protobuf
from factorwind.flightlog.flight import series_of
from factorwind.flightlog.schema import (
    FORMAT,
    FORMAT_V2,
    MESSAGE_ENCODING,
    METADATA_NAME,
    SCHEMA_ENCODING,
    TOPICS,
    VEHICLE_ATTACHMENT,
    VEHICLE_MEDIA_TYPE,
    Topic,
    check_values,
    schema_bytes,
)
from factorwind.vehicle import vehicle_from_toml

_WIND_ESTIMATE_TOPICS = tuple(
    t for t, s in TOPICS.items() if s.schema_name == "factorwind.WindEstimate"
)
_INT64_MAX = np.iinfo(np.int64).max
ENCODINGS = ("json", "compact")
"""``json``: format v1, all JSON; ``compact``: format v2, /imu, /pose and /esc as protobuf."""
_DEFAULT_ENCODING: contextvars.ContextVar[str] = contextvars.ContextVar("flightlog_encoding", default="json")


@contextlib.contextmanager
def default_encoding(encoding: str) -> Iterator[None]:
    """Within the ``with`` block, :func:`write_flight` without ``encoding`` writes ``encoding``.

    How a CLI verb chooses the encoding of files that library code (an
    importer, the simulator) writes through :func:`write_flight`.
    """
    _check_encoding("default_encoding", encoding)
    token = _DEFAULT_ENCODING.set(encoding)
    try:
        yield
    finally:
        _DEFAULT_ENCODING.reset(token)


def _check_encoding(where: object, encoding: str) -> None:
    if encoding not in ENCODINGS:
        raise FlightLogError(f"{where}: encoding {encoding!r}: expected one of {', '.join(ENCODINGS)}")


class FlightWriter:
    """Write one flight log; use as a context manager.

    ``vehicle_toml`` (vehicle file text, checked here) is attached as
    ``vehicle.toml``; ``metadata`` (str keys; str, int, float or bool values,
    non-strings stored as JSON text) goes into the ``factorwind`` metadata
    record together with ``format``.  Times ``t_ns`` are integer nanoseconds
    (MCAP ``log_time``; ``publish_time`` is set equal), strictly increasing
    per topic.  Vectors are in the frames and units of
    :data:`~factorwind.flightlog.TOPICS`: body FRD or world NED, SI.
    ``encoding`` is ``"json"`` (format v1) or ``"compact"`` (format v2:
    protobuf for /imu, /pose and /esc); see :data:`ENCODINGS`.
    """

    def __init__(
        self,
        path: str | Path,
        vehicle_toml: str | None = None,
        metadata: dict[str, object] | None = None,
        encoding: str = "json",
    ):
        self.path = Path(path)
        _check_encoding(self.path, encoding)
        self.encoding = encoding
        record = _metadata_record(self.path, metadata, FORMAT_V2 if encoding == "compact" else FORMAT)
        self._n_rotors = None
        if vehicle_toml is not None:
            source = f"{self.path}:{VEHICLE_ATTACHMENT}"
            self._n_rotors = vehicle_from_toml(vehicle_toml, source).n_rotors
        folder = self.path.parent
        if not folder.is_dir():
            raise FlightLogError(f"{self.path}: cannot write: folder {folder} does not exist")
        self._tmp = folder / f".{self.path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
        try:
            self._file = open(self._tmp, "xb")  # noqa: SIM115 - closed in close() / abort()
        except OSError as exc:
            raise FlightLogError(f"{self.path}: cannot write: {exc.strerror}") from None
        self._channels: dict[str, int] = {}
        self._schemas: dict[tuple[str, str], int] = {}
        self._counts: dict[str, int] = {}
        self._last_t: dict[str, int] = {}
        try:
            self._mcap = Writer(self._file, compression=CompressionType.ZSTD)
            self._mcap.start()
            self._mcap.add_metadata(METADATA_NAME, record)
            if vehicle_toml is not None:
                data = vehicle_toml.encode("utf-8")
                self._mcap.add_attachment(0, 0, VEHICLE_ATTACHMENT, VEHICLE_MEDIA_TYPE, data)
        except BaseException:
            self.abort()
            raise

    def __enter__(self) -> FlightWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def close(self) -> None:
        """Finish the file and move it into place (done by a clean ``with`` exit)."""
        if self._file is None:
            return
        try:
            self._mcap.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            os.replace(self._tmp, self.path)
        except OSError as exc:
            self.abort()
            raise FlightLogError(f"{self.path}: cannot write: {exc}") from None
        except BaseException:
            self.abort()
            raise
        self._file = None

    def abort(self) -> None:
        """Discard the output: close and delete the temporary file (done on an exception)."""
        if self._file is None:
            return
        self._file.close()
        self._file = None
        self._tmp.unlink(missing_ok=True)

    # ------------------------------------------------------------ per sample

    def write_imu(self, t_ns: int, accel, gyro) -> None:
        """accel (3,) specific force, body FRD, m/s²; gyro (3,) body FRD, rad/s."""
        self._write_one("/imu", t_ns, accel=accel, gyro=gyro)

    def write_pose(
        self,
        t_ns: int,
        position,
        velocity,
        orientation,
        angular_velocity=None,
        position_covariance=None,
        velocity_covariance=None,
    ) -> None:
        """position (3,) NED m; velocity (3,) NED m/s; orientation (4,) [w, x, y, z] body→NED;
        angular_velocity (3,) body rad/s; covariances (3, 3) (or 9 row-major), NED."""
        self._write_one(
            "/pose",
            t_ns,
            position=position,
            velocity=velocity,
            orientation=orientation,
            angular_velocity=angular_velocity,
            position_covariance=position_covariance,
            velocity_covariance=velocity_covariance,
        )

    def write_esc(self, t_ns: int, rotor_speed, current, voltage=None) -> None:
        """rotor_speed (n,) rad/s, current (n,) A, voltage (n,) V, in the vehicle's rotor order."""
        self._write_one("/esc", t_ns, rotor_speed=rotor_speed, current=current, voltage=voltage)

    def write_wrench(self, t_ns: int, force, torque) -> None:
        """External force (3,) N and torque (3,) N m about the CoG, body FRD."""
        self._write_one("/external_wrench", t_ns, force=force, torque=torque)

    def write_wind_truth(self, t_ns: int, wind) -> None:
        """wind (3,): the air's velocity at the vehicle, NED, m/s."""
        self._write_one("/wind/truth", t_ns, wind=wind)

    def write_wind_estimate(self, topic: str, t_ns: int, wind, covariance=None, flags=None) -> None:
        """wind (3,) NED m/s and, optionally, covariance (3, 3) (m/s)² and flags (strings) on a wind-estimate topic."""
        if topic not in _WIND_ESTIMATE_TOPICS:
            raise FlightLogError(
                f"{self.path}: {topic!r} is not a wind-estimate topic "
                f"(one of {', '.join(_WIND_ESTIMATE_TOPICS)})"
            )
        fields = {"wind": wind} if covariance is None else {"wind": wind, "covariance": covariance}
        if flags:
            fields["flags"] = list(flags)
        self._write_one(topic, t_ns, **fields)

    def write_contact(self, topic: str, t_ns: int, force, covariance, probability) -> None:
        """On ``/contact`` or ``/contact/smoothed``: force (3,) body FRD N, covariance (3, 3) N², probability 0–1."""
        if TOPICS.get(topic) is None or TOPICS[topic].schema_name != "factorwind.Contact":
            raise FlightLogError(f"{self.path}: {topic!r} is not a contact topic (/contact or /contact/smoothed)")
        self._write_one(topic, t_ns, force=force, covariance=covariance, probability=probability)

    def write_collective_thrust(self, t_ns: int, thrust) -> None:
        """thrust (3,): sum of the rotors' thrust forces, body FRD, N."""
        self._write_one("/collective_thrust", t_ns, thrust=thrust)

    def _write_one(self, topic: str, t_ns: int, **fields) -> None:
        self.write_topic(
            topic, [t_ns], **{k: None if v is None else [v] for k, v in fields.items()}
        )

    # ------------------------------------------------------------ batched

    def write_topic(self, topic: str, t_ns, **arrays) -> None:
        """Write N samples of one topic: ``t_ns`` (N,) int ns; each field (N, *shape).

        Field names and per-sample shapes are those of ``TOPICS[topic]``
        (covariances (N, 3, 3) or (N, 9) row-major); optional fields may be
        left out or None.
        """
        t, datas = self._encode(topic, t_ns, arrays)
        if not len(t):
            return
        self._emit([self._channel(TOPICS[topic])] * len(t), t.tolist(), datas)

    def _write_interleaved(self, batches: list[tuple[str, object, dict]]) -> None:
        """Write several topics' samples merged into one log_time order (stable)."""
        encoded = []
        for topic, t_ns, arrays in batches:
            t, datas = self._encode(topic, t_ns, arrays)
            if len(t):
                encoded.append((self._channel(TOPICS[topic]), t, datas))
        if not encoded:
            return
        t_all = np.concatenate([t for _, t, _ in encoded])
        order = np.argsort(t_all, kind="stable").tolist()
        cids = [cid for cid, t, _ in encoded for _ in range(len(t))]
        datas = [d for _, _, ds in encoded for d in ds]
        self._emit([cids[i] for i in order], t_all[order].tolist(), [datas[i] for i in order])

    def _emit(self, cids: list[int], times: list[int], datas: list[bytes]) -> None:
        add = self._mcap.add_message
        try:
            for cid, t, data in zip(cids, times, datas, strict=True):
                add(cid, t, data, t)
        except OSError as exc:
            raise FlightLogError(f"{self.path}: cannot write: {exc}") from None

    def _binary(self, topic: Topic) -> bool:
        """Whether this topic's messages are protobuf (compact encoding) rather than JSON."""
        return self.encoding == "compact" and topic.name in protobuf.COMPACT_TOPICS

    def _channel(self, topic: Topic) -> int:
        cid = self._channels.get(topic.name)
        if cid is None:
            if self._binary(topic):
                encoding, schema_encoding = protobuf.ENCODING, protobuf.ENCODING
                data = protobuf.file_descriptor_set(topic)
            else:
                encoding, schema_encoding, data = MESSAGE_ENCODING, SCHEMA_ENCODING, schema_bytes(topic)
            sid = self._schemas.get((topic.schema_name, encoding))
            if sid is None:
                sid = self._mcap.register_schema(topic.schema_name, schema_encoding, data)
                self._schemas[(topic.schema_name, encoding)] = sid
            cid = self._mcap.register_channel(topic.name, encoding, sid)
            self._channels[topic.name] = cid
        return cid

    def _encode(self, topic: str, t_ns, arrays: dict) -> tuple[np.ndarray, list[bytes]]:
        """Check one topic's samples and turn them into messages (JSON or protobuf)."""
        if self._file is None:
            raise FlightLogError(f"{self.path}: the writer is closed")
        spec = TOPICS.get(topic)
        if spec is None:
            raise FlightLogError(
                f"{self.path}: unknown topic {topic!r} (known: {', '.join(TOPICS)})"
            )
        first = self._counts.get(topic, 0)
        where = f"{self.path}: topic {topic}"
        t = self._times(where, topic, first, t_ns)
        known = {f.name for f in spec.fields} | set(spec.labels)
        for name in arrays:
            if name not in known:
                raise FlightLogError(
                    f"{where}: unknown field {name!r} (fields: {', '.join(sorted(known))})"
                )
        rows = {}
        for f in spec.fields:
            value = arrays.get(f.name)
            if value is None:
                if f.required:
                    raise FlightLogError(
                        f"{where}, sample {first}: required field {f.name!r} missing"
                    )
                continue
            rows[f.name] = self._rows(where, first, f, value, len(t))
        self._counts[topic] = first + len(t)
        if len(t):
            self._last_t[topic] = int(t[-1])
        if self._binary(spec):
            return t, protobuf.encode(spec, rows, len(t))
        names = list(rows)
        columns = [_json_rows(r) for r in rows.values()]
        template = "{" + ",".join(f'"{name}":[%s]' for name in names) + "}"
        datas = [(template % parts).encode() for parts in zip(*columns, strict=True)]
        for name in spec.labels:
            if arrays.get(name) is not None:
                datas = _with_labels(where, first, name, arrays[name], datas)
        return t, datas

    def _times(self, where: str, topic: str, first: int, t_ns) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t_ns))
        if t.ndim != 1 or (t.size and t.dtype.kind not in "iu"):
            raise FlightLogError(
                f"{where}, sample {first}: t_ns must be a 1-D array of integer nanoseconds, "
                f"got dtype {t.dtype} shape {t.shape}"
            )
        if t.size and (t.min() < 0 or t.max() > _INT64_MAX):
            raise FlightLogError(f"{where}, sample {first}: t_ns must be in [0, 2^63) ns")
        t = t.astype(np.int64)
        previous = self._last_t.get(topic)
        steps = np.diff(t, prepend=t[:1] - 1 if previous is None else [previous])
        bad = np.flatnonzero(steps <= 0)
        if bad.size:
            i = int(bad[0])
            raise FlightLogError(
                f"{where}, sample {first + i}: t_ns {t[i]} does not increase "
                "(a topic's samples must have strictly increasing t_ns)"
            )
        return t

    def _rows(self, where: str, first: int, f, value, n: int) -> np.ndarray:
        """(n, k) float64 rows of one field, checked for shape and finiteness."""
        try:
            a = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise FlightLogError(
                f"{where}, sample {first}: field {f.name!r}: expected numbers"
            ) from None
        if f.size is None:
            if self._n_rotors is None and a.ndim == 2 and a.shape[1] > 0:
                self._n_rotors = a.shape[1]
            shapes = [(n, self._n_rotors)]
            expected = f"({n}, number of rotors)" if self._n_rotors is None else str(shapes[0])
        else:
            shapes = [(n, *f.shape)] + ([(n, f.size)] if len(f.shape) > 1 else [])
            expected = " or ".join(map(str, shapes))
        if a.shape not in shapes:
            raise FlightLogError(
                f"{where}, sample {first}: field {f.name!r}: expected shape {expected} "
                f"({f.unit}), got {a.shape}"
            )
        a = a.reshape(n, -1)
        check_values(where, f.name, a, first)
        return a


def write_flight(path: str | Path, flight, encoding: str | None = None) -> None:
    """Write a whole :class:`~factorwind.flightlog.Flight` (or any object shaped like one).

    All topics are merged into one log_time order; a series without ``t_ns``
    gets ``flight.t0_ns + round(t * 1e9)``.  ``encoding`` is ``"json"`` or
    ``"compact"`` (:class:`FlightWriter`); None means :func:`default_encoding`'s.
    """
    encoding = _DEFAULT_ENCODING.get() if encoding is None else encoding
    t0_ns = int(getattr(flight, "t0_ns", 0))
    batches = []
    for topic, spec in TOPICS.items():
        series = series_of(flight, topic)
        if series is None:
            continue
        t_ns = series.t_ns
        if t_ns is None:
            t_ns = t0_ns + np.round(np.asarray(series.t, dtype=np.float64) * 1e9).astype(np.int64)
        fields = {f.name: getattr(series, f.name) for f in spec.fields}
        fields.update({name: getattr(series, name, None) for name in spec.labels})
        batches.append((topic, t_ns, fields))
    with FlightWriter(
        path,
        vehicle_toml=getattr(flight, "vehicle_toml", None),
        metadata=getattr(flight, "metadata", None),
        encoding=encoding,
    ) as writer:
        writer._write_interleaved(batches)


def _metadata_record(path: Path, metadata: dict | None, fmt: str) -> dict[str, str]:
    """The ``factorwind`` metadata record: format first, then the caller's keys as text.

    A ``format`` key in ``metadata`` (a flight read back and written again)
    is replaced by the writer's own when it names a version this writer can
    write, since the encoding decides the version.
    """
    record = {"format": fmt}
    for key, value in (metadata or {}).items():
        if not isinstance(key, str) or not key:
            raise FlightLogError(f"{path}: metadata key {key!r}: expected a non-empty string")
        if key == "format":
            if value not in (FORMAT, FORMAT_V2):
                expected = f"{FORMAT!r} or {FORMAT_V2!r}"
                raise FlightLogError(f"{path}: metadata 'format' must be {expected}, got {value!r}")
            continue
        if isinstance(value, str):
            record[key] = value
        elif isinstance(value, bool | int | float):
            record[key] = json.dumps(value)
        else:
            raise FlightLogError(
                f"{path}: metadata {key!r}: expected a str, int, float or bool, got {value!r}"
            )
    return record


def _with_labels(where: str, first: int, name: str, labels, datas: list[bytes]) -> list[bytes]:
    """The messages with ``"name":[strings]`` added where a sample has any (a sample without writes no field)."""
    labels = list(labels)
    if len(labels) != len(datas):
        raise FlightLogError(f"{where}, sample {first}: field {name!r}: expected {len(datas)} lists of strings, "
                             f"got {len(labels)}")
    out = []
    for i, (data, row) in enumerate(zip(datas, labels, strict=True)):
        if isinstance(row, str) or not all(isinstance(x, str) for x in row or ()):
            raise FlightLogError(f"{where}, sample {first + i}: field {name!r}: expected a list of strings, "
                                 f"got {row!r}")
        out.append(data[:-1] + f',"{name}":{json.dumps(list(row), ensure_ascii=False)}}}'.encode() if row else data)
    return out


def _json_rows(a: np.ndarray) -> list[str]:
    """(N, k) float64 -> N strings "x,y,z" of shortest round-trip reprs."""
    if not len(a):
        return []
    text = json.dumps(a.tolist(), separators=(",", ":"))
    return text[2:-2].split("],[")
