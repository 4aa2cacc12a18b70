"""Parameter microservice (https://mavlink.io/en/services/parameter.html), both twins.

``ParamStore`` is a typed, ordered store: each ``Param`` has a name (1..16
ASCII characters; on the wire exactly 16 bytes, NUL-padded, with no NUL when
the name is 16 long), a value, a MAV_PARAM_TYPE, a min and max, and an
optional on-change hook.

``ParamServer`` (vehicle) answers PARAM_REQUEST_LIST with every PARAM_VALUE,
PARAM_REQUEST_READ by index (``param_index`` >= 0) or by id (-1), and
PARAM_SET with a range check: accepted or refused, it then broadcasts the
parameter's current value (so a refused set shows the old value), and raises
``ParamChanged`` / ``ParamSetRefused``. Unknown ids and indices get no
PARAM_VALUE, as the protocol says (the client times out), but a STATUSTEXT
warning naming them, as PX4 sends, so the operator sees why.

Integer parameters on the wire. PARAM_VALUE and PARAM_SET carry a float;
MAVLink has two conventions for integer types: *bytewise* (the integer's
bytes are placed in the float's 4 bytes, little-endian; the spec's default,
capability PARAM_ENCODE_BYTEWISE) and *C cast* (the float holds the number,
ArduPilot's way, capability PARAM_ENCODE_C_CAST). We use **bytewise** by
default: it is what the spec describes and what MAVSDK applies to an
autopilot that is not ArduPilot (ours is MAV_AUTOPILOT_GENERIC); C cast is
available with ``int_encoding=ParamEncoding.C_CAST`` on both twins. REAL32
parameters are plain floats either way, which is why the vehicle's tunables
should be REAL32 (MAVProxy, being ArduPilot-minded, shows bytewise integers
as odd tiny floats). Integer values whose 32-bit pattern is a signalling
NaN (int32 -8388607..-4194305 and 2139095041..2143289343, the same bit
patterns as uint32) cannot pass through a Python float unchanged (it
quiets them), so ``ParamStore`` refuses them as defaults and as values.

``ParamClient`` (GCS) lists all parameters (re-requesting missing indices by
PARAM_REQUEST_READ), reads one, and sets one with re-sends until the
broadcast of the new value comes.
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.service import Microservice

m = mavlink

PARAM_ID_LEN = 16
_F32_EXPONENT, _F32_QUIET, _F32_MANTISSA = 0x7F800000, 0x00400000, 0x007FFFFF
PARAM_CAPABILITIES = m.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | (
    m.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
)
"""Capability bits a vehicle with a bytewise ``ParamServer`` adds to AUTOPILOT_VERSION."""

ParamValueT = float | int

# type -> (struct format of the integer, min, max); REAL32 handled apart.
_INT_TYPES: dict[int, tuple[str, int, int]] = {
    m.MAV_PARAM_TYPE_UINT8: ("<B", 0, 0xFF),
    m.MAV_PARAM_TYPE_INT8: ("<b", -0x80, 0x7F),
    m.MAV_PARAM_TYPE_UINT16: ("<H", 0, 0xFFFF),
    m.MAV_PARAM_TYPE_INT16: ("<h", -0x8000, 0x7FFF),
    m.MAV_PARAM_TYPE_UINT32: ("<I", 0, 0xFFFFFFFF),
    m.MAV_PARAM_TYPE_INT32: ("<i", -0x80000000, 0x7FFFFFFF),
}
_F32 = struct.Struct("<f")


class ParamEncoding(enum.Enum):
    """How integer parameters travel in PARAM_VALUE/PARAM_SET's float field."""

    BYTEWISE = "bytewise"
    C_CAST = "c_cast"


def float32(value: float) -> float:
    """``value`` rounded to the nearest float32 (what the wire can hold)."""
    try:
        return float(_F32.unpack(_F32.pack(value))[0])
    except OverflowError:
        return math.copysign(math.inf, value)


def _signalling_nan_bits(value: int, param_type: int) -> bool:
    """Whether the bytewise float of ``value`` (an int of ``param_type``) is a signalling NaN."""
    spec = _INT_TYPES[param_type]
    if struct.calcsize(spec[0]) < 4:
        return False  # the padding zeroes the exponent's top byte
    (bits,) = struct.unpack("<I", struct.pack(spec[0], value))
    return (
        bits & _F32_EXPONENT == _F32_EXPONENT
        and bool(bits & _F32_MANTISSA)
        and not (bits & _F32_QUIET)
    )


def encode_value(value: ParamValueT, param_type: int, encoding: ParamEncoding) -> float:
    """The float to put on the wire for ``value`` of ``param_type``."""
    spec = _INT_TYPES.get(param_type)
    if spec is None:
        return float32(float(value))
    if encoding is ParamEncoding.C_CAST:
        return float(int(value))
    raw = struct.pack(spec[0], int(value)).ljust(4, b"\x00")
    return float(_F32.unpack(raw)[0])


def decode_value(wire: float, param_type: int, encoding: ParamEncoding) -> ParamValueT | None:
    """The value a wire float carries for ``param_type``; None if it is no valid value."""
    spec = _INT_TYPES.get(param_type)
    if spec is None:
        return float(wire)
    fmt, lo, hi = spec
    if encoding is ParamEncoding.C_CAST:
        if not math.isfinite(wire) or wire != int(wire):
            return None
        value = int(wire)
        return value if lo <= value <= hi else None
    try:
        raw = _F32.pack(wire)
    except OverflowError:
        return None
    size = struct.calcsize(fmt)
    return int(struct.unpack(fmt, raw[:size])[0])


def encode_id(name: str) -> bytes:
    return name.encode("ascii")


def valid_name(name: str) -> bool:
    return 1 <= len(name) <= PARAM_ID_LEN and name.isascii() and "\x00" not in name


@dataclass
class Param:
    """One parameter: ``value`` within [``min_value``, ``max_value``] (units in the name)."""

    name: str
    value: ParamValueT
    param_type: int = m.MAV_PARAM_TYPE_REAL32
    min_value: float = -math.inf
    max_value: float = math.inf
    on_change: Callable[[str, ParamValueT], None] | None = None
    description: str = ""
    index: int = field(default=-1)
    integral: bool = False
    """A REAL32 parameter that takes whole numbers only (an enumeration, as a float on
    the wire so that every station shows it plainly)."""

    @property
    def is_int(self) -> bool:
        return self.param_type in _INT_TYPES


class ParamStore:
    """Ordered, typed parameters; the index of a parameter is its order of addition."""

    def __init__(self) -> None:
        self._params: list[Param] = []
        self._by_name: dict[str, Param] = {}

    def add(
        self,
        name: str,
        value: ParamValueT,
        *,
        param_type: int = m.MAV_PARAM_TYPE_REAL32,
        min_value: float | None = None,
        max_value: float | None = None,
        on_change: Callable[[str, ParamValueT], None] | None = None,
        description: str = "",
        integral: bool = False,
    ) -> Param:
        """Add a parameter; int types get their type's range unless narrower bounds are given.

        ``integral`` makes a REAL32 parameter refuse values that are not whole numbers.
        """
        if not valid_name(name):
            raise ValueError(f"param name must be 1..16 ASCII characters: {name!r}")
        if name in self._by_name:
            raise ValueError(f"duplicate param {name!r}")
        if param_type != m.MAV_PARAM_TYPE_REAL32 and param_type not in _INT_TYPES:
            raise ValueError(f"{name}: unsupported MAV_PARAM_TYPE {param_type}")
        spec = _INT_TYPES.get(param_type)
        lo = float(spec[1]) if spec else -math.inf
        hi = float(spec[2]) if spec else math.inf
        lo = lo if min_value is None else max(lo, min_value)
        hi = hi if max_value is None else min(hi, max_value)
        if spec is None:
            # What a station can send is a float32: the ends of the range are too, so
            # the declared maximum itself can be set over the wire.
            lo, hi = float32(lo), float32(hi)
        p = Param(
            name, value, param_type, lo, hi, on_change, description, len(self._params), integral
        )
        if not self.accepts(p, value):
            raise ValueError(f"{name}: default {value!r} outside [{p.min_value}, {p.max_value}]")
        p.value = int(value) if p.is_int else float32(float(value))
        self._params.append(p)
        self._by_name[name] = p
        return p

    def __len__(self) -> int:
        return len(self._params)

    def __iter__(self) -> Iterator[Param]:
        return iter(self._params)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> ParamValueT:
        return self._by_name[name].value

    def get(self, name: str) -> Param | None:
        return self._by_name.get(name)

    def by_index(self, index: int) -> Param | None:
        return self._params[index] if 0 <= index < len(self._params) else None

    @staticmethod
    def accepts(p: Param, value: ParamValueT) -> bool:
        """Whether ``value`` is valid for ``p``: finite, in range, integral for int types
        (and ``integral`` REAL32 ones), and for int types not a signalling NaN on the wire
        (see the module docstring)."""
        if isinstance(value, bool):
            value = int(value)
        if not isinstance(value, int | float) or math.isnan(value):
            return False
        if (p.is_int or p.integral) and (math.isinf(value) or value != int(value)):
            return False
        if not p.is_int:
            value = float32(float(value))  # what would be stored
        if not p.min_value <= value <= p.max_value:
            return False
        return not (p.is_int and _signalling_nan_bits(int(value), p.param_type))

    def set(self, name: str, value: ParamValueT) -> bool:
        """Set ``name`` to ``value`` if valid (hook called on a change); False if refused."""
        p = self._by_name.get(name)
        if p is None or not self.accepts(p, value):
            return False
        new: ParamValueT = int(value) if p.is_int else float32(float(value))
        if new != p.value:
            p.value = new
            if p.on_change is not None:
                p.on_change(name, new)
        return True


@dataclass(frozen=True)
class ParamChanged:
    """Server event: a PARAM_SET changed ``name`` from ``old`` to ``new``."""

    name: str
    old: ParamValueT
    new: ParamValueT
    source_system: int
    now_s: float


@dataclass(frozen=True)
class ParamSetRefused:
    """Server event: a PARAM_SET of ``name`` was refused (out of range, wrong type)."""

    name: str
    requested: float
    source_system: int
    now_s: float


class ParamServer(Microservice):
    """Serves a ``ParamStore``; see the module docstring."""

    def __init__(
        self, store: ParamStore, *, int_encoding: ParamEncoding = ParamEncoding.BYTEWISE
    ) -> None:
        super().__init__()
        self.store = store
        self.int_encoding = int_encoding

    @property
    def capabilities(self) -> int:
        """The AUTOPILOT_VERSION capability bits this server supports (its int encoding)."""
        if self.int_encoding is ParamEncoding.BYTEWISE:
            return PARAM_CAPABILITIES
        return m.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | m.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST

    def value_message(self, p: Param) -> MAVLinkMessage:
        return m.MAVLink_param_value_message(
            encode_id(p.name),
            encode_value(p.value, p.param_type, self.int_encoding),
            p.param_type,
            len(self.store),
            p.index,
        )

    def notify(self, name: str) -> None:
        """Broadcast the current value of ``name`` (after the vehicle changed it itself)."""
        p = self.store.get(name)
        if p is not None:
            self._send(self.value_message(p))

    def handle_param_request_list(self, msg: MAVLinkMessage, now_s: float) -> None:
        for p in self.store:
            self._send(self.value_message(p))

    def handle_param_request_read(self, msg: MAVLinkMessage, now_s: float) -> None:
        if msg.param_index >= 0:
            p = self.store.by_index(msg.param_index)
            if p is None:
                self._send_text(f"unknown param index {msg.param_index}")
                return
        else:
            p = self.store.get(msg.param_id)
            if p is None:
                self._send_text(f"unknown param {msg.param_id}")
                return
        self._send(self.value_message(p))

    def handle_param_set(self, msg: MAVLinkMessage, now_s: float) -> None:
        p = self.store.get(msg.param_id)
        if p is None:
            self._send_text(f"unknown param {msg.param_id}: not set")
            return
        value = decode_value(msg.param_value, p.param_type, self.int_encoding)
        ok = value is not None and (
            not p.is_int or decode_value(
                encode_value(value, p.param_type, self.int_encoding), p.param_type,
                self.int_encoding,
            ) == value
        )  # fmt: skip
        old = p.value
        if ok and value is not None and self.store.set(p.name, value):
            if p.value != old:
                self._emit(ParamChanged(p.name, old, p.value, msg.get_srcSystem(), now_s))
        else:
            self._emit(ParamSetRefused(p.name, msg.param_value, msg.get_srcSystem(), now_s))
        self._send(self.value_message(p))


# -- client ----------------------------------------------------------------------

DEFAULT_PARAM_TIMEOUT_S = 1.0
DEFAULT_PARAM_RETRIES = 3
_READ_BATCH = 10  # missing indices re-requested per timeout round


class ParamSetResult(enum.Enum):
    ACCEPTED = "accepted"
    REFUSED = "refused"  # the vehicle broadcast a different (its current) value
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class ParamInfo:
    """What the client knows of one parameter of the target."""

    name: str
    value: ParamValueT
    param_type: int
    index: int


@dataclass(frozen=True)
class ParamListDone:
    """Client event: the list finished (``complete``) or gave up with ``missing`` indices."""

    target_system: int
    params: dict[str, ParamValueT]
    complete: bool
    missing: tuple[int, ...]
    now_s: float


@dataclass(frozen=True)
class ParamReadDone:
    """Client event: a read ended; ``info`` is None on timeout."""

    target_system: int
    key: str | int
    info: ParamInfo | None
    now_s: float


@dataclass(frozen=True)
class ParamSetDone:
    target_system: int
    name: str
    requested: ParamValueT
    value: ParamValueT | None
    result: ParamSetResult
    now_s: float


@dataclass
class _ListOp:
    deadline_s: float
    tries_left: int
    received: set[int] = field(default_factory=set)


@dataclass
class _Op:
    key: str | int
    deadline_s: float
    tries_left: int
    requested: ParamValueT = 0
    param_type: int = m.MAV_PARAM_TYPE_REAL32


class ParamClient(Microservice):
    """Parameter client of one target (system, component)."""

    def __init__(
        self,
        target_system: int,
        target_component: int = 1,
        *,
        int_encoding: ParamEncoding = ParamEncoding.BYTEWISE,
        timeout_s: float = DEFAULT_PARAM_TIMEOUT_S,
        retries: int = DEFAULT_PARAM_RETRIES,
    ) -> None:
        super().__init__()
        self.target_system = target_system
        self.target_component = target_component
        self.int_encoding = int_encoding
        self.timeout_s = timeout_s
        self.retries = retries
        self.params: dict[str, ParamInfo] = {}
        self.by_index: dict[int, ParamInfo] = {}
        self.count: int | None = None
        self._list: _ListOp | None = None
        self._reads: dict[str | int, _Op] = {}
        self._sets: dict[str, _Op] = {}

    # -- requests --------------------------------------------------------------
    def request_list(self, now_s: float) -> None:
        """Fetch every parameter; ends in ``ParamListDone``."""
        self._list = _ListOp(now_s + self.timeout_s, self.retries)
        self._send_list_request()

    def read(self, key: str | int, now_s: float) -> None:
        """Read one parameter by name or index; ends in ``ParamReadDone``."""
        if isinstance(key, str) and not valid_name(key):
            raise ValueError(f"bad param name {key!r}")
        self._reads[key] = _Op(key, now_s + self.timeout_s, self.retries)
        self._send_read(key)

    def set(
        self, name: str, value: ParamValueT, now_s: float, param_type: int | None = None
    ) -> None:
        """Set ``name`` (type known from a list/read, else ``param_type``, else REAL32)."""
        if not valid_name(name):
            raise ValueError(f"bad param name {name!r}")
        if param_type is None:
            known = self.params.get(name)
            param_type = known.param_type if known else m.MAV_PARAM_TYPE_REAL32
        op = _Op(name, now_s + self.timeout_s, self.retries, value, param_type)
        self._sets[name] = op
        self._send_set(op)

    def busy(self) -> bool:
        return self._list is not None or bool(self._reads) or bool(self._sets)

    def _send_list_request(self) -> None:
        self._send(m.MAVLink_param_request_list_message(self.target_system, self.target_component))

    def _send_read(self, key: str | int) -> None:
        name, index = (key, -1) if isinstance(key, str) else ("", key)
        self._send(
            m.MAVLink_param_request_read_message(
                self.target_system, self.target_component, encode_id(name), index
            )
        )

    def _send_set(self, op: _Op) -> None:
        assert isinstance(op.key, str)
        self._send(
            m.MAVLink_param_set_message(
                self.target_system, self.target_component, encode_id(op.key),
                encode_value(op.requested, op.param_type, self.int_encoding), op.param_type,
            )
        )  # fmt: skip

    # -- packets ---------------------------------------------------------------
    def handle_param_value(self, msg: MAVLinkMessage, now_s: float) -> None:
        if msg.get_srcSystem() != self.target_system:
            return
        if self.target_component not in (0, msg.get_srcComponent()):
            return
        value = decode_value(msg.param_value, msg.param_type, self.int_encoding)
        if value is None:
            return
        info = ParamInfo(msg.param_id, value, msg.param_type, msg.param_index)
        self.params[info.name] = info
        self.count = msg.param_count
        in_range = 0 <= msg.param_index < msg.param_count
        if in_range:
            self.by_index[msg.param_index] = info
        lst = self._list
        if lst is not None and in_range:
            if msg.param_index not in lst.received:
                lst.received.add(msg.param_index)
                lst.deadline_s = now_s + self.timeout_s
                lst.tries_left = self.retries
            if len(lst.received) >= msg.param_count:
                self._finish_list(now_s)
        for key in (info.name, msg.param_index):
            if key in self._reads and (isinstance(key, str) or in_range):
                del self._reads[key]
                self._emit(ParamReadDone(self.target_system, key, info, now_s))
        op = self._sets.pop(info.name, None)
        if op is not None:
            want = encode_value(op.requested, op.param_type, self.int_encoding)
            got = encode_value(value, msg.param_type, self.int_encoding)
            same = want == got or (math.isnan(want) and math.isnan(got))
            result = ParamSetResult.ACCEPTED if same else ParamSetResult.REFUSED
            self._emit(
                ParamSetDone(self.target_system, info.name, op.requested, value, result, now_s)
            )

    def _finish_list(self, now_s: float) -> None:
        lst = self._list
        assert lst is not None
        self._list = None
        count = self.count or 0
        missing = tuple(i for i in range(count) if i not in lst.received)
        got = {self.by_index[i].name: self.by_index[i].value for i in sorted(lst.received)}
        complete = self.count is not None and not missing
        self._emit(ParamListDone(self.target_system, got, complete, missing, now_s))

    # -- timers ------------------------------------------------------------------
    def get_timer(self) -> float | None:
        deadlines = [op.deadline_s for op in (*self._reads.values(), *self._sets.values())]
        if self._list is not None:
            deadlines.append(self._list.deadline_s)
        return min(deadlines) if deadlines else None

    def handle_timer(self, now_s: float) -> None:
        lst = self._list
        if lst is not None and lst.deadline_s <= now_s:
            if lst.tries_left <= 0:
                self._finish_list(now_s)
            else:
                lst.tries_left -= 1
                lst.deadline_s = now_s + self.timeout_s
                if self.count is None:
                    self._send_list_request()
                else:
                    missing = [i for i in range(self.count) if i not in lst.received]
                    for index in missing[:_READ_BATCH]:
                        self._send_read(index)
        for key, op in list(self._reads.items()):
            if op.deadline_s > now_s:
                continue
            if op.tries_left <= 0:
                del self._reads[key]
                self._emit(ParamReadDone(self.target_system, key, None, now_s))
            else:
                op.tries_left -= 1
                op.deadline_s = now_s + self.timeout_s
                self._send_read(key)
        for name, op in list(self._sets.items()):
            if op.deadline_s > now_s:
                continue
            if op.tries_left <= 0:
                del self._sets[name]
                self._emit(
                    ParamSetDone(
                        self.target_system, name, op.requested, None, ParamSetResult.TIMEOUT, now_s
                    )
                )
            else:
                op.tries_left -= 1
                op.deadline_s = now_s + self.timeout_s
                self._send_set(op)
