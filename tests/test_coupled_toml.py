"""``coupled.toml`` against its schema (``bgkcfd._config``), the runner's command-line counts, and the
coupling endpoints: loopback by default, other interfaces only when asked for, with a warning.

The file checks run ``load_case`` on a real case copy (cases/settling) and ``bgkcfd run-coupled`` as a
process (one line on stderr, no traceback, exit 1); the endpoint tests run the real codes over TCP.
"""

from __future__ import annotations

import re
import socket
import subprocess
import sys
import time
import tomllib
import warnings
from pathlib import Path

import pytest

from bgkcfd import CoupledRunError, load_case, run_coupled
from bgkcfd._config import SCHEMA, check_config, reference_table
from bgkcfd._coupled import CoupledRunWarning
from test_runner_faults import variant

REPO = Path(__file__).resolve().parents[1]


def edit_toml(run_dir: Path, table: str, line: str) -> None:
    """Put ``line`` into ``[table]``, replacing the key if the table has it (the table is added if missing)."""
    path = run_dir / "coupled.toml"
    text = path.read_text()
    name = line.split("=")[0].strip()
    m = re.search(rf"^\[{re.escape(table)}\]\n(.*?)(?=^\[|\Z)", text, flags=re.M | re.S)
    if m is None:
        path.write_text(text + f"\n[{table}]\n{line}\n")
        return
    body, n = re.subn(rf"^{re.escape(name)}\s*=.*$", line, m.group(1), count=1, flags=re.M)
    if n == 0:
        body = f"{line}\n" + body
    path.write_text(text[:m.start(1)] + body + text[m.end(1):])


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bgkcfd.cli", *args], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("table,line,words", [
    ("dem", "rankz = 2", "[dem] unknown key rankz (did you mean ranks?); valid: input, ranks, timestep, variables"),
    ("coupling", "timout = 5", "unknown key timout (did you mean timeout?); valid: interval, timeout, lag, endpoint, "
                               "bind_all_interfaces"),
    ("dme", "ranks = 2", "unknown table [dme] (did you mean [dem]?); valid: [dem], [cfd], [coupling], [case]"),
    ("dem", "timestep = nan", "dem.timestep = nan: expected a number > 0 and <= 1 (s), not nan or inf"),
    ("dem", "timestep = inf", "dem.timestep = inf: expected a number > 0 and <= 1 (s), not nan or inf"),
    ("dem", "timestep = \"1e-4\"", "dem.timestep = '1e-4': expected a number > 0"),
    ("dem", "variables = \"abc\"", "dem.variables = 'abc': expected a table of NAME = number or string"),
    ("dem", "variables = { d = nan }", "dem.variables.d = nan: expected a finite number"),
    ("dem", "variables = { steps = 5 }", "variable 'steps' is set by the runner"),
    ("dem", "ranks = true", "dem.ranks = True: expected an integer > 0"),
    ("dem", "ranks = 100000", "dem.ranks = 100000: expected an integer > 0 and <= 1024"),
    ("cfd", "split = \"w\"", "cfd.split = 'w': expected one of 'x', 'y', 'z'"),
    ("cfd", "prepare = \"blockMesh\"", "cfd.prepare = 'blockMesh': expected a list of strings"),
    ("coupling", "timeout = 1e20", "coupling.timeout = 1e+20: expected a number >= 0.1 and <= 86400 (s)"),
    ("coupling", "timeout = 0", "coupling.timeout = 0: expected a number >= 0.1 and <= 86400 (s)"),
    ("coupling", "endpoint = \"tcp://127.0.0.1:99999999999\"", "port 99999999999: expected 1 to 65535"),
    ("coupling", "endpoint = \"udp://x\"", "expected 'ipc' or 'tcp://HOST:PORT'"),
    ("coupling", "endpoint = \"tcp://*:5600\"", "host * is not a loopback address"),
    ("coupling", "endpoint = \"tcp://192.0.2.7:5600\"", "set coupling.bind_all_interfaces = true"),
])
def test_bad_key_is_one_line_without_traceback(tmp_path: Path, table: str, line: str, words: str) -> None:
    run_dir = variant(tmp_path)
    if table == "dem" and line.startswith("variables"):
        path = run_dir / "coupled.toml"
        path.write_text(re.sub(r"^variables = .*$", line, path.read_text(), count=1, flags=re.M))
    else:
        edit_toml(run_dir, table, line)
    with pytest.raises(CoupledRunError) as err:
        load_case(run_dir)
    assert words in str(err.value)
    assert str(err.value).startswith(str(run_dir / "coupled.toml"))
    out = cli("run-coupled", str(run_dir))
    assert out.returncode == 1
    assert "Traceback" not in out.stderr
    assert out.stderr.count("\n") == 1 and words in out.stderr, out.stderr
    assert not (run_dir / "cfd" / "constant" / "polyMesh").exists()  # refused before anything ran


def test_malformed_toml_is_one_line(tmp_path: Path) -> None:
    run_dir = variant(tmp_path)
    (run_dir / "coupled.toml").write_text((run_dir / "coupled.toml").read_text() + "\n[dem\nranks = 2\n")
    out = cli("run-coupled", str(run_dir))
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert "coupled.toml: not valid TOML:" in out.stderr and "line" in out.stderr
    assert out.stderr.count("\n") == 1


def test_section_that_is_not_a_table(tmp_path: Path) -> None:
    run_dir = variant(tmp_path)
    path = run_dir / "coupled.toml"
    path.write_text("dem = 3\n" + path.read_text().replace("[dem]", "[dem_old]"))
    with pytest.raises(CoupledRunError, match=r"dem = 3: expected a table \[dem\]"):
        load_case(run_dir)


def test_missing_required_key(tmp_path: Path) -> None:
    run_dir = variant(tmp_path)
    path = run_dir / "coupled.toml"
    path.write_text(re.sub(r"^interval = .*\n", "", path.read_text(), flags=re.M))
    with pytest.raises(CoupledRunError, match=r"coupling.interval is missing: expected an integer > 0"):
        load_case(run_dir)


@pytest.mark.parametrize("option", ["--dem-ranks", "--cfd-ranks"])
@pytest.mark.parametrize("value", ["0", "-2", "1.5", "x"])
def test_cli_counts_must_be_positive(tmp_path: Path, option: str, value: str) -> None:
    run_dir = variant(tmp_path)
    out = cli("run-coupled", str(run_dir), option, value)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"argument {option}: " in out.stderr and value in out.stderr and "expected an integer" in out.stderr
    assert not (run_dir / "cfd" / "constant" / "polyMesh").exists()


def test_python_overrides_are_checked(tmp_path: Path) -> None:
    run_dir = variant(tmp_path)
    with pytest.raises(CoupledRunError, match=r"dem_ranks = 0: expected an integer > 0"):
        load_case(run_dir, dem_ranks=0)
    with pytest.raises(CoupledRunError, match=r"cfd_ranks = 2.0: expected an integer > 0"):
        load_case(run_dir, cfd_ranks=2.0)  # type: ignore[arg-type]


def test_every_case_file_passes_and_every_key_is_documented() -> None:
    for path in sorted(REPO.glob("cases/*/coupled.toml")):
        values = check_config(tomllib.loads(path.read_text()), str(path))
        assert values["dem.timestep"] > 0 and values["coupling.interval"] > 0
    table = reference_table()
    for k in SCHEMA:
        assert f"| `{k.name}` |" in table and k.doc and k.allowed()
    # the keys of the module docstring's example are keys of the schema
    import bgkcfd._coupled as coupled

    doc = coupled.__doc__ or ""
    example = doc[doc.index("    [dem]"):doc.index("End time")]
    parsed = tomllib.loads(re.sub(r"^    ", "", example, flags=re.M))
    names = {f"{t}.{k}" for t, keys in parsed.items() for k in keys}
    assert names <= {k.name for k in SCHEMA}, names - {k.name for k in SCHEMA}


def free_port(count: int = 1) -> int:
    """A port p with p ... p + count - 1 free on every interface."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("", 0))
            port = s.getsockname()[1]
        if port + count > 65535:
            continue
        try:
            for k in range(count):
                with socket.socket() as s:
                    s.bind(("", port + k))
        except OSError:
            continue
        return port
    raise RuntimeError("no free port")


def listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp) listening on a TCP port."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, state = row.split()[1], row.split()[3]
            if state == "0A" and int(local.rsplit(":", 1)[1], 16) == port:
                found.append(local.rsplit(":", 1)[0])
    return found


@pytest.mark.openfoam
def test_default_endpoint_is_a_private_ipc_folder(tmp_path: Path) -> None:
    run_dir = variant(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CoupledRunWarning)
        run_coupled(run_dir, progress=None)
    run = (run_dir / "cfd" / "constant" / "couplingRun").read_text()
    endpoint = re.search(r'endpoint\s+"([^"]+)"', run).group(1)
    assert endpoint.startswith("ipc://") and "bgkcfd-" in endpoint
    assert not Path(endpoint[len("ipc://"):]).parent.exists()  # removed after the run


@pytest.mark.openfoam
def test_loopback_tcp_runs_without_warning(tmp_path: Path) -> None:
    run_dir = variant(tmp_path)
    port = free_port()
    edit_toml(run_dir, "coupling", f'endpoint = "tcp://127.0.0.1:{port}"')
    with warnings.catch_warnings():
        warnings.simplefilter("error", CoupledRunWarning)
        run_coupled(run_dir, progress=None)
    assert f'"tcp://127.0.0.1:{port}"' in (run_dir / "cfd" / "constant" / "couplingRun").read_text()
    assert (run_dir / "dem" / "final.txt").exists()  # the DEM ran to its end over that socket


@pytest.mark.openfoam
def test_all_interfaces_need_the_option_and_warn(tmp_path: Path) -> None:
    run_dir = variant(tmp_path, end=0.2)  # long enough to see the listening socket
    port = free_port()
    edit_toml(run_dir, "coupling", f'endpoint = "tcp://*:{port}"')
    refused = cli("run-coupled", str(run_dir))
    assert refused.returncode == 1 and "--bind-all-interfaces" in refused.stderr
    proc = subprocess.Popen([sys.executable, "-m", "bgkcfd.cli", "run-coupled", str(run_dir),
                             "--bind-all-interfaces"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen: list[str] = []
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline and not seen:
        seen = listening(port)
        time.sleep(0.05)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "bgkcfd: warning: coupling endpoint tcp://*:" in err and "reachable from other machines" in err
    assert seen and all(set(a) == {"0"} for a in seen), seen  # bound to 0.0.0.0 / ::, every interface
    assert f'"tcp://*:{port}"' in (run_dir / "cfd" / "constant" / "couplingRun").read_text()


def test_reference_doc_is_the_schema() -> None:
    """docs/coupled-toml.md holds the table of every key as the schema renders it (no drift)."""
    import re
    from pathlib import Path

    from bgkcfd._config import reference_table

    doc = (Path(__file__).resolve().parents[1] / "docs" / "coupled-toml.md").read_text()
    block = re.search(r"<!-- begin coupled-toml-keys -->\n(.*)\n<!-- end coupled-toml-keys -->", doc, re.S)
    assert block and block.group(1) == reference_table()


def test_lag_must_be_0_or_1() -> None:
    """coupling.lag is fix cfd/coupling's lag: 0 or 1, anything else refused in one line."""
    from bgkcfd._config import ConfigError, check_config

    assert check_config({"dem": {"timestep": 1e-4}, "coupling": {"interval": 10}}, "coupled.toml")["coupling.lag"] == 0
    with pytest.raises(ConfigError, match="lag"):
        check_config({"dem": {"timestep": 1e-4}, "coupling": {"interval": 10, "lag": 2}}, "coupled.toml")
