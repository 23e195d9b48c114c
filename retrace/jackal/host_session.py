"""The host (rosserial server) side of one session with the Jackal MCU, as a pure state machine.

Frames and times go in, frames to write and decoded messages come out; the driver process does
the serial I/O. Follows rosserial_server's lifecycle (docs/jackal-rosserial.md §4, §7.3, §9):
request topics, learn ids from the TopicInfo answers (never hard-coded), check the md5 of every topic
it decodes and refuse to drive on a mismatch of ``cmd_drive`` or ``feedback`` (a mismatched
``status`` or ``imu/data_raw`` is not decoded), answer every time request, and start over when
the MCU falls silent. A TopicInfo lost on the way (one corrupted frame) must not leave a topic
out for the whole session: while a topic the driver relies on (``wanted``: status, and the IMU
when it steers the heading) is not announced, topics are requested again every
``request_retry_s``, as a rosserial host does until it has heard of every topic.

States: ``handshaking`` (topics requested, retried every ``request_retry_s``), ``synced``
(driving), ``refused`` (an md5 mismatch: no Drive is ever framed; topics are re-requested every
``refused_retry_s`` in case the MCU is replaced).
"""

from __future__ import annotations

import collections
import dataclasses

from retrace.jackal import jackal_messages as jm
from retrace.jackal import rosserial

HANDSHAKING, SYNCED, REFUSED = "handshaking", "synced", "refused"


@dataclasses.dataclass(frozen=True)
class SessionConfig:
    """Timers of the session, in seconds."""

    request_retry_s: float = 1.0  # rosserial_server attempt_interval
    sync_timeout_s: float = 5.0  # no time request / TopicInfo this long → resync (timeout_interval)
    silence_s: float = 1.0  # no Feedback this long while synced → resync (the MCU fell silent)
    refused_retry_s: float = 2.0
    stale_feedback_s: float = 0.1  # Feedback older than this is flagged stale (§7.3)
    topic_window_s: float = 1.0  # TopicInfo accepted this long after a request, ignored otherwise
    #: Publishers of the MCU the driver relies on besides feedback: asked for again until announced.
    wanted: tuple[str, ...] = (jm.STATUS.name,)


@dataclasses.dataclass
class Reaction:
    """What one frame caused: frames to write to the MCU and decoded messages for the driver."""

    writes: list[bytes] = dataclasses.field(default_factory=list)
    messages: list[object] = dataclasses.field(default_factory=list)
    error: str | None = None  # why the frame's payload was refused (counted as decode_errors)


class HostSession:
    """One rosserial session from the host's side; no I/O, no clock (times are arguments)."""

    REQUIRED = (jm.CMD_DRIVE, jm.FEEDBACK)
    #: Topics whose md5 is checked: a mismatch on the first two refuses driving, on the others
    #: the topic is not decoded.
    CHECKED = (jm.CMD_DRIVE, jm.FEEDBACK, jm.STATUS, jm.IMU)

    def __init__(self, config: SessionConfig | None = None) -> None:
        self.config = config or SessionConfig()
        self.state = HANDSHAKING
        self.counts: collections.Counter[str] = collections.Counter()
        self.publishers: dict[str, jm.TopicInfo] = {}  # the MCU's publishers, by name
        self.subscribers: dict[str, jm.TopicInfo] = {}  # the MCU's subscribers, by name
        self.mismatches: tuple[str, ...] = ()
        self._by_id: dict[int, tuple[str, jm.TopicInfo]] = {}
        self._request_s = -1e18
        self._sync_wall_s = self._sync_clock_s = 0.0
        self.last_feedback_s: float | None = None
        self.last_feedback_clock_s: float | None = None
        self._drive_id: int | None = None

    # ---------------------------------------------------------------- lifecycle
    def begin(self, now_s: float) -> list[bytes]:
        """Start (or restart) the handshake: forget every id, request topics."""
        self._clear()
        self.state = HANDSHAKING
        self._request_s = now_s
        self.counts["handshakes"] += 1
        return [rosserial.encode_frame(rosserial.ID_PUBLISHER)]

    def end(self) -> None:
        """The link is gone (port closed): forget every id until :meth:`begin` is called again."""
        self._clear()
        self.state = HANDSHAKING
        self._request_s = -1e18

    def _clear(self) -> None:
        self.publishers.clear()
        self.subscribers.clear()
        self._by_id.clear()
        self._drive_id = None
        self.mismatches = ()
        self.last_feedback_s = self.last_feedback_clock_s = None

    @property
    def synced(self) -> bool:
        return self.state == SYNCED

    @property
    def drive_topic_id(self) -> int | None:
        """The id the MCU announced for ``cmd_drive`` in this session (None unless synced)."""
        return self._drive_id if self.synced else None

    @property
    def missing(self) -> tuple[str, ...]:
        """The wanted publishers the MCU has not announced in this session."""
        return tuple(name for name in self.config.wanted if name not in self.publishers)

    def feedback_stale(self, now_s: float) -> bool:
        """True if synced but the newest Feedback is older than ``stale_feedback_s``."""
        if not self.synced:
            return False
        last = self.last_feedback_s if self.last_feedback_s is not None else self._sync_wall_s
        return now_s - last > self.config.stale_feedback_s

    def poll(self, now_s: float, clock_s: float | None = None) -> list[bytes]:
        """Timers: handshake retries and loss of sync. ``now_s`` is wall (monotonic) time;
        ``clock_s`` the process clock, which must also agree that the sync timer ran out (a slow
        simulation sends its time requests slowly in wall time)."""
        clock_s = now_s if clock_s is None else clock_s
        cfg = self.config
        if self.state == HANDSHAKING and now_s - self._request_s >= cfg.request_retry_s:
            self.counts["handshake_retries"] += 1
            return self.begin(now_s)
        if self.state == REFUSED and now_s - self._request_s >= cfg.refused_retry_s:
            return self.begin(now_s)
        if self.state == SYNCED and self.missing and now_s - self._request_s >= cfg.request_retry_s:
            self._request_s = now_s  # ask again (the ids known so far stay valid)
            self.counts["topic_rerequests"] += 1
            return [rosserial.encode_frame(rosserial.ID_PUBLISHER)]
        if self.state == SYNCED:
            last_feedback = self.last_feedback_s if self.last_feedback_s is not None else self._sync_wall_s
            last_clock = (self.last_feedback_clock_s if self.last_feedback_clock_s is not None
                          else self._sync_clock_s)
            # both clocks: a simulation held by lockstep is quiet in wall time, not in its own
            silent = now_s - last_feedback > cfg.silence_s and clock_s - last_clock > cfg.silence_s
            unsynced = (now_s - self._sync_wall_s > cfg.sync_timeout_s
                        and clock_s - self._sync_clock_s > cfg.sync_timeout_s)
            if silent or unsynced:
                self.counts["sessions_lost"] += 1
                self.counts["lost_silence" if silent else "lost_sync"] += 1
                zero = self.drive_frame(0.0, 0.0)  # a last zero on the old id, in case it hears
                return ([zero] if zero else []) + self.begin(now_s)
        return []

    # ---------------------------------------------------------------- frames in
    def on_frame(self, frame: rosserial.Frame, now_s: float, time_ns: int,
                 clock_s: float | None = None) -> Reaction:
        """Handle one valid frame from the MCU received at ``now_s``; ``time_ns`` answers time
        requests."""
        clock_s = now_s if clock_s is None else clock_s
        out = Reaction()
        tid = frame.topic_id
        try:
            if tid == rosserial.ID_TIME:
                jm.Time.decode(frame.payload)  # a request carries Time{0,0}; check the layout
                out.writes.append(rosserial.encode_frame(rosserial.ID_TIME, jm.Time.from_ns(time_ns).encode()))
                self.counts["time_replies"] += 1
                self._sync_wall_s, self._sync_clock_s = now_s, clock_s
            elif tid in (rosserial.ID_PUBLISHER, rosserial.ID_SUBSCRIBER):
                self._on_topic_info(tid, jm.TopicInfo.decode(frame.payload), now_s, clock_s)
            elif tid == rosserial.ID_LOG:
                out.messages.append(jm.Log.decode(frame.payload))
            elif tid >= rosserial.FIRST_USER_TOPIC_ID and self.synced and tid in self._by_id:
                name, _ = self._by_id[tid]
                if name == jm.FEEDBACK.name:
                    out.messages.append(jm.Feedback.decode(frame.payload))
                    self.last_feedback_s, self.last_feedback_clock_s = now_s, clock_s
                    self.counts["feedback_frames"] += 1
                elif name == jm.STATUS.name and jm.STATUS.name not in self.mismatches:
                    out.messages.append(jm.Status.decode(frame.payload))
                    self.counts["status_frames"] += 1
                elif name == jm.IMU.name and jm.IMU.name not in self.mismatches:
                    out.messages.append(jm.Imu.decode(frame.payload))
                    self.counts["imu_frames"] += 1
                else:
                    self.counts["ignored_topic_frames"] += 1
            else:
                self.counts["unknown_topic_frames"] += 1
        except jm.RosDecodeError as exc:
            self.counts["decode_errors"] += 1
            out.error = f"topic {tid}: {exc}"
        return out

    def _on_topic_info(self, kind: int, info: jm.TopicInfo, now_s: float, clock_s: float) -> None:
        if now_s - self._request_s > self.config.topic_window_s:
            self.counts["unexpected_topic_info"] += 1  # not an answer to our request: ignore it
            return
        if info.topic_id < rosserial.FIRST_USER_TOPIC_ID:
            self.counts["bad_topic_info"] += 1
            return
        table = self.publishers if kind == rosserial.ID_PUBLISHER else self.subscribers
        old = table.get(info.name)
        if old is not None:
            self._by_id.pop(old.topic_id, None)
        table[info.name] = info
        self._by_id[info.topic_id] = (info.name, info)
        self.counts["topic_infos"] += 1
        self._sync_wall_s, self._sync_clock_s = now_s, clock_s
        self._evaluate(now_s)

    def _evaluate(self, now_s: float) -> None:
        drive = self.subscribers.get(jm.CMD_DRIVE.name)
        feedback = self.publishers.get(jm.FEEDBACK.name)
        announced = {**self.publishers, jm.CMD_DRIVE.name: drive}
        mismatches = [spec.name for spec in self.CHECKED
                      if announced.get(spec.name) is not None and announced[spec.name].md5sum != spec.md5sum]
        if mismatches != list(self.mismatches):
            self.mismatches = tuple(mismatches)
            if mismatches:
                self.counts["md5_mismatches"] += 1
        if any(name in (jm.CMD_DRIVE.name, jm.FEEDBACK.name) for name in mismatches):
            self.state = REFUSED
            self._drive_id = None
            return
        if drive is not None and feedback is not None and self.state != SYNCED:
            self.state = SYNCED
            self._drive_id = drive.topic_id
            self.last_feedback_s = None
            self._sync_wall_s = now_s
            self.counts["sessions"] += 1

    # ---------------------------------------------------------------- frames out
    def drive_frame(self, left_radps: float, right_radps: float, mode: int = jm.MODE_VELOCITY) -> bytes | None:
        """A Drive frame on this session's ``cmd_drive`` id; None unless synced (refuse to drive)."""
        topic = self.drive_topic_id
        if topic is None:
            return None
        return rosserial.encode_frame(topic, jm.Drive(mode, left_radps, right_radps).encode())

    def wifi_frame(self, connected: bool) -> bytes | None:
        """``wifi_connected`` if the MCU subscribes to it in this session."""
        info = self.subscribers.get(jm.WIFI_CONNECTED.name)
        if not self.synced or info is None or info.md5sum != jm.MD5_BOOL:
            return None
        return rosserial.encode_frame(info.topic_id, jm.Bool(connected).encode())
