"""The keys of ``coupled.toml``: one schema, the checks made against it, and its reference table.

Every key the runner reads is a `Key` of `SCHEMA`, with its type, default,
allowed range and a one-line description; `check_config` refuses anything
else (an unknown table or key is named with the valid ones), and
`reference_table` prints the schema as a Markdown table.

Examples
--------
>>> check_config({"dem": {"timestep": 1e-4}, "coupling": {"interval": 10}}, "coupled.toml")["coupling.timeout"]
60.0
"""

from __future__ import annotations

import difflib
import ipaddress
import math
import re
from dataclasses import dataclass
from typing import Any

REQUIRED: Any = object()
"""Default of a key that must be given."""

# -var names the runner sets itself; a DEM variable of the same name would replace them
RUNNER_VARIABLES = ("endpoint", "interval", "timeout", "lag", "bind_all_interfaces", "dt", "steps", "checkpoint",
                    "restart", "restartfile")

MAX_RANKS = 1024
# the codes accept the same range (fix cfd/coupling's timeout, zmqParcelSource's timeout and handshakeTimeout)
MIN_TIMEOUT = 0.1
MAX_TIMEOUT = 86400.0


class ConfigError(ValueError):
    """``coupled.toml`` (or an override of one of its keys) has a bad value; one line per problem."""


@dataclass(frozen=True)
class Key:
    """One key of ``coupled.toml``.

    Attributes
    ----------
    name
        ``table.key``.
    kind
        ``int``, ``float``, ``str``, ``bool``, ``list[str]`` or ``table`` (``table``: NAME = number or string).
    default
        The value when absent, or `REQUIRED`.
    doc
        One line: what the key does.
    low, high
        Bounds of a number (None: unbounded); ``low_open``: the lower bound itself is excluded.
    choices
        The allowed strings of a ``str`` key (None: any).
    form
        The allowed values in words, where the kind and bounds do not say it.
    unit
        Unit of a number, for the reference.
    """

    name: str
    kind: str
    default: Any
    doc: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] | None = None
    unit: str = ""
    form: str = ""

    @property
    def table(self) -> str:
        return self.name.split(".", 1)[0]

    @property
    def key(self) -> str:
        return self.name.split(".", 1)[1]

    def allowed(self) -> str:
        """The allowed values in words (``an integer > 0 and <= 1024``)."""
        if self.form:
            return self.form
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        what = {"int": "an integer", "float": "a number", "str": "a string", "bool": "true or false",
                "list[str]": "a list of strings", "table": "a table of NAME = number or string"}[self.kind]
        bounds = []
        if self.low is not None:
            bounds.append(f"> {_num(self.low)}" if self.low_open else f">= {_num(self.low)}")
        if self.high is not None:
            bounds.append(f"<= {_num(self.high)}")
        return what + (" " + " and ".join(bounds) if bounds else "") + (f" ({self.unit})" if self.unit else "")


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else repr(x)


SCHEMA: tuple[Key, ...] = (
    Key("dem.input", "str", "dem/in.dem", "LIGGGHTS input, relative to the case folder; must exist"),
    Key("dem.ranks", "int", 1, "MPI ranks of LIGGGHTS (one coupling channel each); --dem-ranks overrides it",
        low=0, low_open=True, high=MAX_RANKS),
    Key("dem.timestep", "float", REQUIRED, "DEM time step; the coupling window is interval x timestep",
        low=0.0, low_open=True, high=1.0, unit="s"),
    Key("dem.variables", "table", {}, "extra `-var NAME VALUE` for the DEM input; NAME is a LIGGGHTS variable name "
        "other than those the runner sets (" + ", ".join(RUNNER_VARIABLES) + ")"),
    Key("cfd.case", "str", "cfd", "OpenFOAM case folder for bgkParcelFoam, relative to the case folder; must exist"),
    Key("cfd.ranks", "int", 1, "MPI ranks of bgkParcelFoam; more than 1 decomposes the case (method simple); "
        "--cfd-ranks overrides it", low=0, low_open=True, high=MAX_RANKS),
    Key("cfd.prepare", "list[str]", ["blockMesh"], "OpenFOAM commands run in the CFD case before the first run "
        "(only while it has no constant/polyMesh)"),
    Key("cfd.split", "str", "z", "axis across which more than one CFD rank cuts the mesh into slabs",
        choices=("x", "y", "z")),
    Key("coupling.interval", "int", REQUIRED, "DEM steps per exchange; interval x timestep must be a whole number "
        "of CFD steps (deltaT)", low=0, low_open=True, high=2**31 - 1),
    Key("coupling.timeout", "float", 60.0, "longest wait of either code for the other (also the CFD's wait for "
        "the DEM at start)", low=MIN_TIMEOUT, high=MAX_TIMEOUT, unit="s"),
    Key("coupling.lag", "int", 0, "fix cfd/coupling `lag`: 0 lock step; 1 the DEM integrates window n with the "
        "answer to window n-1 while the CFD solves window n (both codes busy; costs accuracy like a lock-step "
        "window 2-4 times longer); passed to the DEM input as ${lag}", low=0, high=1),
    Key("coupling.endpoint", "str", "ipc", "`ipc`: Unix sockets in a private temporary folder (this machine only); "
        "`tcp://HOST:PORT`: channel r on port PORT + r; HOST must be a loopback address unless "
        "bind_all_interfaces is true", form="'ipc' or 'tcp://HOST:PORT' (PORT + dem.ranks - 1 <= 65535)"),
    Key("coupling.bind_all_interfaces", "bool", False, "allow a tcp endpoint on `*`, `0.0.0.0` or a network "
        "address: the CFD then accepts connections from other machines, and admits the one with the run's token "
        "(warned at start); --bind-all-interfaces sets it; written as bindAllInterfaces for the CFD, passed to "
        "the DEM input as ${bind_all_interfaces} (yes/no) for fix cfd/coupling's keyword of that name"),
    Key("case.*", "table", {}, "free-form values for a case driver (CoupledCase.extra); not read by the runner "
        "itself. `bgkcfd run-case` reads `case.cfd_variables` (a path inside the case, e.g. "
        "`cfd/constant/caseVariables`): before each run it writes `[dem.variables]` there for the OpenFOAM "
        "dictionaries to `#include` (cases written by `bgkcfd new-case`, docs/new-case.md)",
        form="a table (any keys)"),
)

_BY_NAME = {k.name: k for k in SCHEMA}
_TABLES = tuple(dict.fromkeys(k.table for k in SCHEMA))
_VAR_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def key(name: str) -> Key:
    """The `Key` called ``table.key``."""
    return _BY_NAME[name]


def check_value(k: Key, value: Any, where: str) -> Any:
    """``value`` for key ``k`` converted to its kind (int, float, ...), or `ConfigError`.

    Parameters
    ----------
    k
        The key.
    value
        The value as TOML (or a command line) gave it.
    where
        How to name it in the message (``coupled.toml: dem.ranks``, ``--dem-ranks``).
    """
    def bad(extra: str = "") -> ConfigError:
        return ConfigError(f"{where} = {value!r}: expected {k.allowed()}{extra}")

    if isinstance(value, float) and not math.isfinite(value):
        raise bad(", not nan or inf")

    if k.kind in ("int", "float"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad()
        if k.kind == "int" and not isinstance(value, int):
            raise bad()
        if k.low is not None and (value <= k.low if k.low_open else value < k.low):
            raise bad()
        if k.high is not None and value > k.high:
            raise bad()
        return int(value) if k.kind == "int" else float(value)
    if k.kind == "str":
        if not isinstance(value, str) or (k.choices is not None and value not in k.choices):
            raise bad()
        return value
    if k.kind == "bool":
        if not isinstance(value, bool):
            raise bad()
        return value
    if k.kind == "list[str]":
        if not isinstance(value, list) or not all(isinstance(v, str) and v.strip() for v in value):
            raise bad()
        return list(value)
    if k.kind == "table":
        if not isinstance(value, dict):
            raise bad()
        if k.name == "case.*":
            return dict(value)
        out = {}
        for name, v in value.items():
            if not _VAR_NAME.match(name):
                raise ConfigError(f"{where}: variable name {name!r}: expected letters, digits and '_' "
                                  "(not starting with a digit)")
            if name in RUNNER_VARIABLES:
                raise ConfigError(f"{where}: variable {name!r} is set by the runner; the runner's variables are "
                                  + ", ".join(RUNNER_VARIABLES))
            if isinstance(v, bool) or not isinstance(v, (int, float, str)):
                raise ConfigError(f"{where}.{name} = {v!r}: expected a number or a string")
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError(f"{where}.{name} = {v!r}: expected a finite number")
            if isinstance(v, str) and (not v.strip() or "\n" in v):
                raise ConfigError(f"{where}.{name} = {v!r}: expected a non-empty one-line string")
            out[name] = repr(v) if isinstance(v, float) else str(v)
        return out
    raise AssertionError(k.kind)


def _unknown(what: str, name: str, valid: list[str]) -> str:
    close = difflib.get_close_matches(name, valid, n=1)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return f"unknown {what} {name}{hint}; valid: {', '.join(valid)}"


def check_config(cfg: dict[str, Any], source: str) -> dict[str, Any]:
    """Check a parsed ``coupled.toml`` against `SCHEMA`.

    Parameters
    ----------
    cfg
        The parsed file (``tomllib.loads``).
    source
        Its name for the messages.

    Returns
    -------
    dict
        Every key of the schema (``table.key``) with its value or default (``case.*``: the [case] table).

    Raises
    ------
    ConfigError
        Unknown tables or keys (named with the valid ones), missing required keys, wrong types,
        non-finite numbers, values out of range; one line per problem.
    """
    problems: list[str] = []
    out: dict[str, Any] = {}
    tables = [f"[{t}]" for t in _TABLES]
    for table in cfg:
        if table not in _TABLES:
            problems.append(f"{source}: " + (_unknown("table", f"[{table}]", tables) if isinstance(cfg[table], dict)
                                             else _unknown("top-level key", table, tables)))
        elif not isinstance(cfg[table], dict):
            problems.append(f"{source}: {table} = {cfg[table]!r}: expected a table [{table}]")
    for table in _TABLES:
        given = cfg.get(table, {})
        if not isinstance(given, dict):
            continue
        keys = [k for k in SCHEMA if k.table == table]
        if keys[0].key == "*":
            try:
                out[keys[0].name] = check_value(keys[0], given, f"{source}: [{table}]")
            except ConfigError as e:
                problems.append(str(e))
            continue
        valid = [k.key for k in keys]
        for name in given:
            if name not in valid:
                problems.append(f"{source}: [{table}] " + _unknown("key", name, valid))
        for k in keys:
            if k.key not in given:
                if k.default is REQUIRED:
                    problems.append(f"{source}: {k.name} is missing: expected {k.allowed()} ({k.doc})")
                else:
                    out[k.name] = list(k.default) if isinstance(k.default, list) else (
                        dict(k.default) if isinstance(k.default, dict) else k.default)
                continue
            try:
                out[k.name] = check_value(k, given[k.key], f"{source}: {k.name}")
            except ConfigError as e:
                problems.append(str(e))
    if problems:
        raise ConfigError("\n".join(problems))
    return out


@dataclass(frozen=True)
class Endpoint:
    """Where the CFD binds and the DEM connects (base endpoints: channel r on port + r).

    ``exposed``: the CFD listens beyond the loopback interface.
    """

    bind: str
    connect: str
    exposed: bool


_WILDCARDS = ("*", "0.0.0.0", "::", "[::]")


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def parse_endpoint(text: str, *, dem_ranks: int, bind_all_interfaces: bool, where: str = "coupling.endpoint",
                   ipc_folder: str | None = None) -> Endpoint:
    """The endpoints of ``coupling.endpoint`` (``ipc`` or ``tcp://HOST:PORT``).

    Parameters
    ----------
    text
        The key's value.
    dem_ranks
        Channels: ports PORT ... PORT + dem_ranks - 1 must be valid.
    bind_all_interfaces
        Allow a HOST that is not a loopback address.
    where
        How to name the key in messages.
    ipc_folder
        With ``ipc``: the (private) folder of the sockets.

    Raises
    ------
    ConfigError
        Not ``ipc`` or ``tcp://HOST:PORT``, a port out of 1..65535 for some channel, or a non-loopback
        HOST without ``bind_all_interfaces``.
    """
    if text == "ipc":
        base = f"ipc://{ipc_folder or '<folder>'}/ch{{channel}}"
        return Endpoint(bind=base, connect=base, exposed=False)
    m = re.fullmatch(r"tcp://(\[[0-9A-Fa-f:.]+\]|[^:/\[\]]+):(\d+)", text)
    if not m:
        raise ConfigError(f"{where} = {text!r}: expected 'ipc' or 'tcp://HOST:PORT'")
    host, port = m.group(1), int(m.group(2))
    if not 1 <= port <= 65536 - dem_ranks:
        raise ConfigError(f"{where} = {text!r}: port {port}: expected 1 to {65536 - dem_ranks} (the {dem_ranks} "
                          f"channel(s) use ports {port} to {port + dem_ranks - 1})")
    if _is_loopback(host):
        return Endpoint(bind=text, connect=text, exposed=False)
    if not bind_all_interfaces:
        raise ConfigError(f"{where} = {text!r}: host {host} is not a loopback address, so the CFD would accept "
                          "connections from other machines; set coupling.bind_all_interfaces = true "
                          "(or --bind-all-interfaces) to allow it, or use 127.0.0.1")
    connect_host = "127.0.0.1" if host in _WILDCARDS else host
    bind_host = "*" if host in _WILDCARDS else host
    return Endpoint(bind=f"tcp://{bind_host}:{port}", connect=f"tcp://{connect_host}:{port}", exposed=True)


def reference_table() -> str:
    """`SCHEMA` as a Markdown table: key | type | default | allowed | meaning."""
    rows = ["| key | type | default | allowed | meaning |", "|---|---|---|---|---|"]
    for k in SCHEMA:
        default = "required" if k.default is REQUIRED else (
            "`" + (repr(k.default).replace("'", '"') if not isinstance(k.default, bool)
                   else str(k.default).lower()) + "`")
        rows.append(f"| `{k.name}` | {k.kind} | {default} | {k.allowed()} | {k.doc} |")
    return "\n".join(rows)
