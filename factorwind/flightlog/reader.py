"""Read a flight log (format v1 or v2) into a :class:`~factorwind.flightlog.Flight`, whole or in time windows.

One linear pass over the file (:mod:`~factorwind.flightlog.records`) gathers
the messages of the topics asked for, a chunk at a time and without a Python
call per message; each topic is then decoded at once (JSON by
:mod:`~factorwind.flightlog.jsondecode`, protobuf by
:mod:`~factorwind.flightlog.protobuf`) and checked vectorised: schema, field
presence, array length, finiteness, strictly increasing ``log_time`` in file
order.  Every problem raises one :class:`~factorwind.errors.FlightLogError`
naming the file and, where it applies, the topic, sample index (0-based, in
file order) and field.  A gap is not an error: it gives one
:class:`~factorwind.errors.FlightLogWarning` per topic and an entry in
``Flight.gaps``.

:func:`iter_chunks` reads the same file as consecutive time windows, holding
only what one window and one MCAP chunk need (for files whose topics are
interleaved in time, as every factorwind writer stores them).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.records import Channel

from factorwind.errors import FlightLogError, FlightLogWarning, VehicleError
from factorwind.flightlog import protobuf
from factorwind.flightlog.flight import SERIES_TYPES, Flight, Series
from factorwind.flightlog.jsondecode import decode_json_topic, no_labels
from factorwind.flightlog.records import CORRUPT, Piece, Scan, open_mcap, scan_records
from factorwind.flightlog.schema import (
    FORMATS,
    MESSAGE_ENCODING,
    METADATA_NAME,
    SCHEMA_ENCODING,
    SCHEMA_NAMES,
    TOPICS,
    VEHICLE_ATTACHMENT,
    Topic,
    check_values,
)

GAP_FACTOR = 5.0
"""A gap is a step in log_time longer than GAP_FACTOR median periods and GAP_MIN_S."""
GAP_MIN_S = 0.1


def read_flight(
    path: str | Path,
    required: Iterable[str] = ("/imu", "/pose"),
    topics: Iterable[str] | None = None,
) -> Flight:
    """Read and validate a flight log.

    ``topics`` (default: every topic of :data:`TOPICS`) are the topics to
    decode, the ``required`` ones always among them; the others are skipped
    unread (their messages are neither decoded nor checked).  ``required``
    topics must hold at least one message.  Unknown topics are ignored.
    ``Flight.t0_ns`` is the first ``log_time`` over every known topic in the
    file, whichever are decoded, so ``t`` does not depend on ``topics``.
    Raises :class:`FlightLogError` on a bad file; an invalid attached
    ``vehicle.toml`` raises ``VehicleError`` only where ``flight.vehicle`` is
    used (``Flight.use_vehicle`` replaces it); warns :class:`FlightLogWarning`
    once per topic with gaps.
    """
    path = Path(path)
    selected, required = _selection(required, topics)
    log = _Log(path)
    readers: dict[str, _TopicReader] = {}
    decoded: dict[str, list[tuple[np.ndarray, dict[str, np.ndarray]]]] = {}
    with open_mcap(path) as f:
        # each chunk's messages are decoded as they come: memory holds arrays, not message bytes
        for name, piece in scan_records(path, f, log.scan, lambda ch: ch.topic if ch.topic in selected else None):
            if name not in readers:
                readers[name] = _TopicReader(log, TOPICS[name])
            decoded.setdefault(name, []).append(readers[name].decode(piece))
    log.check_required(required)
    flight = log.flight()
    for name in [t for t in TOPICS if t in decoded]:
        readers[name].check_vehicle(flight)
        parts = decoded.pop(name)
        t_ns = np.concatenate([t for t, _ in parts])
        arrays = {k: np.concatenate([a[k] for _, a in parts]) for k in parts[0][1]}
        del parts
        _attach(flight, TOPICS[name], readers[name].series(flight, t_ns, arrays))
    for name in flight.topics:
        flight.gaps[name] = _gaps(path, name, flight.series(name).t)
    return flight


def iter_chunks(
    path: str | Path,
    seconds: float = 1.0,
    required: Iterable[str] = ("/imu", "/pose"),
    topics: Iterable[str] | None = None,
) -> Iterator[Flight]:
    """Read a flight log as consecutive time windows of ``seconds``, each a :class:`Flight`.

    Window k holds the samples with ``t_ns`` in ``[t0_ns + k·seconds,
    t0_ns + (k+1)·seconds)`` of every topic read (an empty series when a
    topic has none there) and ``span = (k·seconds, (k+1)·seconds)`` in s since
    ``t0_ns``; windows come in order, with no gaps, up to the last sample.
    ``t0_ns``, ``t``, the metadata, vehicle and every check are those of
    :func:`read_flight` (the concatenated windows equal its arrays bit for
    bit), except that gaps are not reported.  Memory is bounded by one window
    plus one MCAP chunk for files whose topics are interleaved in time (as
    factorwind writes them); a file written topic after topic is still read
    correctly but buffers up to the whole flight.
    """
    path = Path(path)
    if not np.isfinite(seconds) or seconds <= 0:
        raise FlightLogError(f"{path}: iter_chunks seconds must be a positive number, got {seconds!r}")
    selected, required = _selection(required, topics)
    summary = topic_summary(path)
    present = {t: n for t, (n, _) in summary.items() if n and t in TOPICS}
    missing = [t for t in required if t not in present]
    if missing:
        listed = _describe(summary)
        raise FlightLogError(f"{path}: required topic(s) {', '.join(missing)} missing; the file has {listed}")
    names = [t for t in TOPICS if t in selected and t in present]
    if names:
        yield from _Stream(path, seconds, names, present).windows()


def topic_summary(path: str | Path) -> dict[str, tuple[int, str]]:
    """Every topic in an MCAP file -> (message count, schema name), without decoding messages.

    Uses the file's statistics record when it has one; raises
    :class:`FlightLogError` when the file is missing, not MCAP or truncated.
    """
    path = Path(path)
    with open_mcap(path) as f:
        f.seek(0)
        try:
            summary = make_reader(f).get_summary()
        except CORRUPT:
            summary = None
        if summary is not None and summary.statistics is not None:
            result: dict[str, tuple[int, str]] = {}
            for cid, channel in summary.channels.items():
                count = summary.statistics.channel_message_counts.get(cid, 0)
                schema = summary.schemas.get(channel.schema_id)
                old = result.get(channel.topic, (0, ""))
                result[channel.topic] = (old[0] + count, old[1] or (schema.name if schema else ""))
            return dict(sorted(result.items()))
    log = _Log(path)
    with open_mcap(path) as f:
        for _ in scan_records(path, f, log.scan, lambda ch: None):
            pass
    return log.counts()


# ---------------------------------------------------------------- the file as a whole


def _selection(required: Iterable[str], topics: Iterable[str] | None) -> tuple[set[str], tuple[str, ...]]:
    required = tuple(required)
    chosen = tuple(TOPICS) if topics is None else tuple(topics)
    for what, names in (("required", required), ("asked for", chosen)):
        for name in names:
            if name not in TOPICS:
                raise FlightLogError(f"unknown topic {name!r} {what} (known: {', '.join(TOPICS)})")
    return set(chosen) | set(required), required


class _Log:
    """What the scan of one file found, and the checks that need the whole file."""

    def __init__(self, path: Path):
        self.path = path
        self.scan = Scan()

    def counts(self) -> dict[str, tuple[int, str]]:
        result: dict[str, tuple[int, str]] = {}
        for cid, channel in self.scan.channels.items():
            old = result.get(channel.topic, (0, ""))
            result[channel.topic] = (old[0] + self.scan.counts.get(cid, 0), old[1] or self.schema_name(channel))
        return dict(sorted(result.items()))

    def schema_name(self, channel: Channel) -> str:
        schema = self.scan.schemas.get(channel.schema_id)
        return "" if schema is None else schema.name

    def check_required(self, required: tuple[str, ...]) -> None:
        counts = self.counts()
        missing = [t for t in required if not counts.get(t, (0, ""))[0]]
        if missing:
            raise FlightLogError(
                f"{self.path}: required topic(s) {', '.join(missing)} missing; the file has {_describe(counts)}"
            )

    def flight(self) -> Flight:
        """The Flight before its series: metadata (format checked), vehicle, t0_ns."""
        metadata = self.scan.metadata.get(METADATA_NAME, {})
        fmt = metadata.get("format")
        if fmt is not None and fmt not in FORMATS:
            raise FlightLogError(
                f"{self.path}: metadata '{METADATA_NAME}' gives format {fmt!r}; this reader reads "
                f"{' and '.join(map(repr, FORMATS))}"
            )
        flight = Flight(path=self.path, metadata=metadata, vehicle_toml=self.vehicle_toml())
        firsts = [
            t for cid, t in self.scan.first_ns.items() if self.scan.channels[cid].topic in TOPICS and t < 2**63
        ]
        flight.t0_ns = min(firsts, default=0)
        return flight

    def vehicle_toml(self) -> str | None:
        found = [a for a in self.scan.attachments if a.name == VEHICLE_ATTACHMENT]
        if not found:
            return None
        if len(found) > 1:
            raise FlightLogError(f"{self.path}: {len(found)} attachments named {VEHICLE_ATTACHMENT}; expected one")
        try:
            return found[0].data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise FlightLogError(f"{self.path}: attachment {VEHICLE_ATTACHMENT} is not UTF-8 text: {exc}") from None

    def encoding(self, topic: Topic) -> str:
        """The message encoding of a topic's channels, after checking their schema and encodings."""
        where = f"{self.path}: topic {topic.name}"
        channels = [c for c in self.scan.channels.values() if c.topic == topic.name]
        found = set()
        for channel in channels:
            schema = self.scan.schemas.get(channel.schema_id)
            if schema is None:
                raise FlightLogError(f"{where} has no schema; expected {topic.schema_name!r}")
            if schema.name != topic.schema_name:
                other = SCHEMA_NAMES.get(schema.name)
                hint = f" (the schema of {other.name})" if other else " (not a factorwind schema)"
                raise FlightLogError(f"{where} has schema {schema.name!r}{hint}; expected {topic.schema_name!r}")
            allowed = {MESSAGE_ENCODING: SCHEMA_ENCODING}
            if topic.name in protobuf.COMPACT_TOPICS:
                allowed[protobuf.ENCODING] = protobuf.ENCODING
            if channel.message_encoding not in allowed:
                raise FlightLogError(
                    f"{where}: message encoding {channel.message_encoding!r}; expected "
                    f"{' or '.join(map(repr, allowed))}"
                )
            if schema.encoding != allowed[channel.message_encoding]:
                raise FlightLogError(
                    f"{where}: schema encoding {schema.encoding!r}; expected "
                    f"{allowed[channel.message_encoding]!r} for message encoding {channel.message_encoding!r}"
                )
            found.add(channel.message_encoding)
        if len(found) > 1:
            raise FlightLogError(f"{where}: channels with message encodings {sorted(found)}; expected one")
        return found.pop()


def _attach(flight: Flight, topic: Topic, series: Series) -> None:
    holder = getattr(flight, topic.attribute)
    if isinstance(holder, dict):  # estimates, contacts: keyed by topic
        holder[topic.name] = series
    else:
        setattr(flight, topic.attribute, series)


# ---------------------------------------------------------------- one topic


class _TopicReader:
    """Decodes and checks the samples of one topic, a piece at a time, counting samples across pieces."""

    def __init__(self, log: _Log, topic: Topic):
        self.topic = topic
        self.where = f"{log.path}: topic {topic.name}"
        self.encoding = log.encoding(topic)
        self.count = 0
        self.last_ns: int | None = None
        self.rotors: int | None = None
        self.rotor_field: str | None = None
        self.fields: set[str] | None = None

    def decode(self, piece: Piece) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The piece's (N,) log_times and field -> (N, *shape) arrays (sample indices continue from earlier pieces)."""
        t_ns = self._log_times(piece.times)
        if self.encoding == protobuf.ENCODING:
            arrays = protobuf.decode_protobuf_topic(self.where, self.topic, piece.data, piece.lengths, self.count)
        else:
            arrays = decode_json_topic(self.where, self.topic, piece.data.tobytes(), piece.lengths, self.count)
        arrays = self._checked(arrays)
        self.count += len(t_ns)
        if len(t_ns):
            self.last_ns = int(t_ns[-1])
        return t_ns, arrays

    def series(self, flight: Flight, t_ns: np.ndarray, arrays: dict[str, np.ndarray]) -> Series:
        return SERIES_TYPES[self.topic.schema_name](t=(t_ns - flight.t0_ns) / 1e9, t_ns=t_ns, **arrays)

    def check_vehicle(self, flight: Flight) -> None:
        """A per-rotor field must have one number per rotor of the attached vehicle, when there is one."""
        if self.rotors is None or flight.vehicle_toml is None:
            return
        try:
            n = flight.vehicle.n_rotors
        except VehicleError:  # reported where the vehicle is used: --vehicle may replace the attachment
            return
        if self.rotors != n:
            raise FlightLogError(
                f"{self.where}, sample 0: field {self.rotor_field!r}: expected {n} numbers (one per rotor "
                f"of the attached {VEHICLE_ATTACHMENT}), got {self.rotors}"
            )

    def _log_times(self, t_ns: np.ndarray) -> np.ndarray:
        """(N,) int64 log_time, checked strictly increasing in file order (also across pieces)."""
        if (t_ns < 0).any():
            raise FlightLogError(f"{self.where}: log_time beyond 2^63 ns")
        before = [] if self.last_ns is None else [self.last_ns]
        full = np.concatenate([np.array(before, dtype=np.int64), t_ns])
        steps = np.diff(full)
        bad = np.flatnonzero(steps <= 0)
        if bad.size:
            b = int(bad[0])
            i = self.count - len(before) + b + 1
            what = "duplicate timestamp: the same" if steps[b] == 0 else "time goes backwards: before"
            raise FlightLogError(
                f"{self.where}, sample {i}: {what} log_time as sample {i - 1} "
                f"({full[b + 1]} ns vs {full[b]} ns); a topic's samples must have strictly "
                "increasing log_time in file order"
            )
        return t_ns

    def _checked(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Field names, presence, lengths (rotor count) and values; -> (N, *shape) arrays."""
        where, first = self.where, self.count
        known = {f.name for f in self.topic.fields}
        for name in arrays:
            if name not in known and name not in self.topic.labels:
                raise FlightLogError(
                    f"{where}, sample {first}: unknown field {name!r} (fields: {', '.join(sorted(known))})"
                )
        out = {}
        for f in self.topic.fields:
            values = arrays.get(f.name)
            if values is None:
                if f.required:
                    raise FlightLogError(f"{where}, sample {first}: required field {f.name!r} missing")
                continue
            if f.size is None:
                if self.rotors is None:
                    self.rotors, self.rotor_field = values.shape[1], f.name
                expected, why = self.rotors, f" (one per rotor, as in {self.rotor_field})"
            else:
                expected, why = f.size, ""
            if values.shape[1] != expected:
                raise FlightLogError(
                    f"{where}, sample {first}: field {f.name!r}: expected {expected} numbers{why}, "
                    f"got {values.shape[1]}"
                )
            check_values(where, f.name, values, first)
            shape = (values.shape[1],) if f.size is None else f.shape
            out[f.name] = values.reshape((len(values), *shape))
        for name in self.topic.labels:  # optional per message: a piece without any holds empty ones
            out[name] = arrays[name] if name in arrays else no_labels(len(next(iter(out.values()), ())))
        if self.fields is None:
            self.fields = set(out)
        elif set(out) != self.fields:
            name = sorted(set(out) ^ self.fields)[0]
            where_missing = "these samples" if name in self.fields else "earlier samples"
            raise FlightLogError(f"{where}, sample {first}: field {name!r} (present in other samples) "
                                 f"missing in {where_missing}")
        return out


def _describe(counts: dict[str, tuple[int, str]]) -> str:
    listed = [f"{t} ({n} x {s or 'no schema'})" for t, (n, s) in counts.items() if n]
    return ", ".join(listed) if listed else "no messages"


def topic_gaps(path: str | Path, topic: str, t: np.ndarray) -> list[tuple[float, float]]:
    """The gaps in ``topic``'s sample times ``t`` (s) as :func:`read_flight` finds and warns of them: for a
    series joined from :func:`iter_chunks`' windows, which report none."""
    return _gaps(Path(path), topic, t)


def _gaps(path: Path, topic: str, t: np.ndarray) -> list[tuple[float, float]]:
    """Gaps in ``t`` (s): steps longer than GAP_FACTOR median periods and GAP_MIN_S."""
    if len(t) < 2:
        return []
    steps = np.diff(t)
    at = np.flatnonzero((steps > GAP_FACTOR * np.median(steps)) & (steps > GAP_MIN_S))
    gaps = [(float(t[i]), float(t[i + 1])) for i in at]
    if gaps:
        k = int(at[np.argmax(steps[at])])
        warnings.warn(
            f"{path}: topic {topic}: {len(gaps)} gap(s) in the data, the longest "
            f"{steps[k]:.3g} s from t = {t[k]:.3f} s; estimators treat a gap as missing data",
            FlightLogWarning,
            stacklevel=3,
        )
    return gaps


# ---------------------------------------------------------------- time windows


@dataclass
class _Pending:
    """Decoded samples of one topic not yet handed out."""

    reader: _TopicReader
    parts: list[Series] = field(default_factory=list)
    latest_ns: int | None = None
    shapes: dict[str, tuple[int, ...]] | None = None
    """Per-sample shape of each field present (from the first samples), for empty windows."""


class _Stream:
    """The windows of one file; ``present`` maps every known topic in the file to its message count."""

    def __init__(self, path: Path, seconds: float, names: list[str], present: dict[str, int]):
        self.path = path
        self.seconds = seconds
        self.names = names
        self.present = present

    def windows(self) -> Iterator[Flight]:
        log = _Log(self.path)
        pending: dict[str, _Pending] = {}
        waiting: list[tuple[str, Piece]] = []
        base: Flight | None = None
        k = 0
        with open_mcap(self.path) as f:
            pieces = scan_records(self.path, f, log.scan, lambda ch: ch.topic if ch.topic in self.names else None)
            for name, piece in pieces:
                if base is None:
                    waiting.append((name, piece))
                    seen = {log.scan.channels[c].topic for c in log.scan.first_ns}
                    if not set(self.present) <= seen:
                        continue  # t0_ns is the first log_time over every known topic: wait for all
                    base = log.flight()
                    pending = {n: _Pending(_TopicReader(log, TOPICS[n])) for n in self.names}
                    for n, p in waiting:
                        self._add(base, pending[n], p)
                    waiting = []
                else:
                    self._add(base, pending[name], piece)
                while self._ready(base, pending, k):
                    yield self._window(base, pending, k)
                    k += 1
        if base is None:  # fewer topics than the summary promised: take what there is
            base = log.flight()
            pending = {n: _Pending(_TopicReader(log, TOPICS[n])) for n in self.names}
            for n, p in waiting:
                self._add(base, pending[n], p)
        last = max((p.latest_ns for p in pending.values() if p.latest_ns is not None), default=None)
        while last is not None and self._edge(base, k) <= last:
            yield self._window(base, pending, k)
            k += 1

    def _ready(self, base: Flight, pending: dict[str, _Pending], k: int) -> bool:
        """Whether window k is complete and not past the samples read so far."""
        latest = max((p.latest_ns for p in pending.values() if p.latest_ns is not None), default=None)
        if latest is None or self._edge(base, k) > latest:
            return False
        return all(self._past(p, self._edge(base, k + 1)) for p in pending.values())

    def _past(self, p: _Pending, edge: int) -> bool:
        """Whether no sample of this topic before ``edge`` can still come: one at or past it came, or all did."""
        done = p.reader.count >= self.present[p.reader.topic.name]
        return done or (p.latest_ns is not None and p.latest_ns >= edge)

    def _edge(self, base: Flight, k: int) -> int:
        return base.t0_ns + round(k * self.seconds * 1e9)

    @staticmethod
    def _add(base: Flight, pending: _Pending, piece: Piece) -> None:
        series = pending.reader.series(base, *pending.reader.decode(piece))
        pending.reader.check_vehicle(base)
        if len(series):
            pending.parts.append(series)
            pending.latest_ns = int(series.t_ns[-1])
            if pending.shapes is None:
                pending.shapes = {k: v.shape[1:] for k, v in vars(series).items() if isinstance(v, np.ndarray)}

    def _window(self, base: Flight, pending: dict[str, _Pending], k: int) -> Flight:
        end = self._edge(base, k + 1)
        flight = Flight(
            path=base.path,
            t0_ns=base.t0_ns,
            metadata=base.metadata,
            vehicle_toml=base.vehicle_toml,
            span=(k * self.seconds, (k + 1) * self.seconds),
        )
        for name, p in pending.items():
            now, later = [], []
            for part in p.parts:
                cut = int(np.searchsorted(part.t_ns, end))
                if cut:
                    now.append(_take(part, slice(0, cut)))
                if cut < len(part):
                    later.append(_take(part, slice(cut, None)))
            p.parts = later
            _attach(flight, TOPICS[name], _concat(TOPICS[name], now, p.shapes or self._shapes(base, TOPICS[name])))
        return flight

    @staticmethod
    def _shapes(base: Flight, topic: Topic) -> dict[str, tuple[int, ...]]:
        """Per-sample shapes of a topic's required fields, before any sample was read."""
        rotors = base.vehicle.n_rotors if base.vehicle is not None else 0
        shapes: dict[str, tuple[int, ...]] = {"t": (), "t_ns": ()}
        for f in topic.fields:
            if f.required:
                shapes[f.name] = (rotors,) if f.size is None else f.shape
        return shapes


def _take(series: Series, rows: slice) -> Series:
    values = {k: (v[rows] if isinstance(v, np.ndarray) else v) for k, v in vars(series).items()}
    return type(series)(**values)


def _concat(topic: Topic, parts: list[Series], shapes: dict[str, tuple[int, ...]]) -> Series:
    cls = SERIES_TYPES[topic.schema_name]
    if len(parts) == 1:
        return parts[0]
    if not parts:
        empty = {k: np.zeros((0, *shape), dtype=np.int64 if k == "t_ns" else np.float64) for k, shape in shapes.items()}
        return cls(**empty)
    names = [k for k, v in vars(parts[0]).items() if v is not None]
    return cls(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in names})
