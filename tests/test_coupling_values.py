"""Values that cross the coupling are checked on both sides before any arithmetic uses them.

DEM side, ``fix cfd/coupling`` in liggghts-bgk against a Python CFD peer run
from this file: a parcel whose position is not finite, whose velocity is not
finite or faster than light, or whose radius (1 nm to 1 m), parcelCount
(> 0, <= 1e20) or density (> 0, <= 1e5 kg/m^3) is out of range is not sent; an answer with Ksl not finite or < 0, a gas
velocity not finite or faster than light, an explicit force not finite, a
cell_id < -1, or a cell volume that is not a finite number > 0 for a cell
(cell_id >= 0) is refused.

CFD side, bgkParcelFoam's ``zmqParcelSource`` (the packedBed mesh, 4 x 4 x
25 cells) against a Python DEM peer run from this file: a parcel whose
position is not finite, whose velocity is not finite or faster than light,
whose radius, n_p or density is out of those ranges (also finite values
whose drag or volume fraction would overflow), or whose tag is negative
ends the solver with a FatalError.

Every probe runs the real programs and asserts that the code exits non-zero
within seconds (much less than the coupling timeout, so it did not wait for
its peer), not by a floating-point trap (SIGFPE, exit 136); that its one
error names the field and the value (and the atom or the channel, step and
parcel tag); and that the peer received an ABORT carrying that text. The
controls run the same peers with good values, and with the edge values that
are allowed (Ksl 0, cell_id -1 with cell volume 0), to the end.

The peers, as scripts::

    python test_coupling_values.py cfd --endpoint EP --interval N --result R.json \
        [--at K --tag T --set FIELD=VALUE ...]
    python test_coupling_values.py dem --endpoint EP --interval N --dt DT --exchanges E \
        --result R.json [--at K --tag T --set FIELD=VALUE ...]

``--set`` replaces the value of FIELD in the row of parcel T at the K-th
exchange (counted from 0); VALUE is one number, or x,y,z for a vector field.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import numpy.typing as npt
import pytest

import bgk_coupling as bc

# -- the peers (run as scripts) ---------------------------------------------------------------
VECTOR_FIELDS = {"position", "velocity", "gas_velocity", "explicit_force"}
INTEGER_FIELDS = {"tag", "cell_id"}


def _peer_parser(role: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"test_coupling_values.py {role}")
    p.add_argument("--endpoint", required=True)
    p.add_argument("--interval", type=int, required=True, help="DEM steps per exchange")
    p.add_argument("--timeout", type=float, default=30.0)
    p.add_argument("--result", required=True, help="JSON: steps answered, ABORT text or BYE")
    p.add_argument("--at", type=int, default=-1, help="exchange (from 0) whose row gets the --set values")
    p.add_argument("--tag", type=int, default=1, help="parcel whose row gets the --set values")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    if role == "dem":
        p.add_argument("--dt", type=float, required=True, help="DEM time step [s]")
        p.add_argument("--exchanges", type=int, required=True)
        p.add_argument("--parcels", type=int, default=40)
    return p


def _overrides(items: Sequence[str]) -> dict[str, npt.NDArray[np.generic]]:
    """``FIELD=VALUE`` (VALUE one number or x,y,z) to arrays of the field's type."""
    out: dict[str, npt.NDArray[np.generic]] = {}
    for item in items:
        field, _, text = item.partition("=")
        dtype = np.int64 if field in INTEGER_FIELDS else np.float64
        value = np.array([int(w) if dtype is np.int64 else float(w) for w in text.split(",")], dtype=dtype)
        if field in VECTOR_FIELDS and value.size != 3:
            raise SystemExit(f"--set {item}: {field} takes x,y,z")
        out[field] = value if field in VECTOR_FIELDS else value.reshape(())
    return out


def _inject(arrays: dict[str, npt.NDArray[np.generic]], tag: int,
            values: Mapping[str, npt.NDArray[np.generic]]) -> None:
    """Put `values` into the row of parcel `tag` (the row is found before the tag itself may change)."""
    rows = np.flatnonzero(arrays["tag"] == tag)
    if rows.size != 1:
        raise SystemExit(f"parcel {tag} is not in this exchange ({arrays['tag'].tolist()})")
    for field, value in values.items():
        arrays[field] = arrays[field].copy()
        arrays[field][rows[0]] = value


def _finish(path: str, steps: list[int], outcome: str, text: str) -> None:
    Path(path).write_text(json.dumps({"steps": steps, "outcome": outcome, "text": text}))


def cfd_peer(argv: Sequence[str]) -> int:
    """A CFD stand-in: every parcel in cell tag - 1 (1 um^3), a small drag, no gas velocity or explicit force."""
    a = _peer_parser("cfd").parse_args(argv)
    bad = _overrides(a.set)
    ch = bc.Channel(bc.ZmqTransport(bc.channel_endpoint(a.endpoint, 0), bind=True), role="cfd", channel=0,
                    dem_ranks=1, coupling_interval=a.interval, timeout=a.timeout, software="test_coupling_values cfd")
    steps: list[int] = []
    try:
        ch.handshake()
        while (req := ch.recv_parcels()) is not None:
            r = req.arrays
            n = r["tag"].size
            answer = {"tag": r["tag"], "ksl": 1e-7 * r["n_p"], "gas_velocity": np.zeros((n, 3)),
                      "explicit_force": np.zeros((n, 3)), "cell_id": (r["tag"] - 1).astype(np.int64),
                      "cell_volume": np.full(n, 1e-18)}
            if len(steps) == a.at:
                _inject(answer, a.tag, bad)
            ch.send_parcels(req.step, req.time, answer)
            steps.append(req.step)
    except bc.PeerAbortError as exc:
        _finish(a.result, steps, "abort", exc.reason)
        return 0
    except bc.CouplingError as exc:
        _finish(a.result, steps, "error", str(exc))
        return 1
    ch.close()
    _finish(a.result, steps, "bye", "")
    return 0


def dem_parcels(n: int) -> dict[str, npt.NDArray[np.generic]]:
    """`n` resting glass parcels of 0.3 mm, tags 1..n, spread through the packedBed's bed (z 1 ... 4 cm)."""
    k = np.arange(n)
    position = np.column_stack([0.0005 + 0.001 * (k % 8), 0.0005 + 0.001 * ((k // 8) % 8),
                                0.0105 + 0.0005 * k]).astype(np.float64)
    return {"tag": (k + 1).astype(np.int64), "position": position, "velocity": np.zeros((n, 3)),
            "radius": np.full(n, 1.5e-4), "n_p": np.full(n, 2.0), "density": np.full(n, 2500.0)}


def dem_peer(argv: Sequence[str]) -> int:
    """A DEM stand-in: the parcels of `dem_parcels` at every exchange, the first at step 0."""
    a = _peer_parser("dem").parse_args(argv)
    bad = _overrides(a.set)
    ch = bc.Channel(bc.ZmqTransport(bc.channel_endpoint(a.endpoint, 0), bind=False), role="dem", channel=0,
                    dem_ranks=1, coupling_interval=a.interval, timeout=a.timeout, software="test_coupling_values dem")
    steps: list[int] = []
    try:
        ch.handshake()
        for k in range(a.exchanges):
            parcels = dem_parcels(a.parcels)
            if k == a.at:
                _inject(parcels, a.tag, bad)
            step = k * a.interval
            ch.send_parcels(step, step * a.dt, parcels)
            reply = ch.recv_parcels()
            if reply is None:
                _finish(a.result, steps, "bye", f"the CFD side ended at exchange {k}")
                return 1
            steps.append(reply.step)
    except bc.PeerAbortError as exc:
        _finish(a.result, steps, "abort", exc.reason)
        return 0
    except bc.CouplingError as exc:
        _finish(a.result, steps, "error", str(exc))
        return 1
    ch.close()
    _finish(a.result, steps, "done", "")
    return 0


if __name__ == "__main__":
    roles = {"cfd": cfd_peer, "dem": dem_peer}
    if len(sys.argv) < 2 or sys.argv[1] not in roles:
        sys.exit("usage: test_coupling_values.py cfd|dem ...")
    sys.exit(roles[sys.argv[1]](sys.argv[2:]))


# -- the tests ---------------------------------------------------------------------------------
from test_fix_cfd_coupling import Peer, deck, ipc_base, peers  # noqa: E402,F401  (fixtures)
from test_openfoam_coupled_bed import CASE, _coupled_case, _sh  # noqa: E402

from bgkcfd import read_dump  # noqa: E402
from bgkcfd._liggghts import find_launcher, mpi_environment  # noqa: E402

PEER_TIMEOUT = 30.0  # s, the coupling timeout on both sides: a probe that waited for it is far too slow
DEM_LIMIT = 12.0  # s, a failing liggghts-bgk run from start to exit on a loaded 2-core machine
CFD_LIMIT = 20.0  # s, the same for bgkParcelFoam, with the OpenFOAM environment sourced
SIGFPE_EXIT = 128 + signal.SIGFPE  # what a shell reports for a floating-point trap
NAN = r"-?nan"  # the sign of a NaN depends on how it was made

POSITIONS = np.array([[0.002, 0.003, 0.004], [0.005, 0.006, 0.007]])
DEM_STEPS, DEM_EVERY = 50, 10  # exchanges at steps 0, 10, ..., 40 (the one at 50 waits for a next run)
VARIABLES = "variable inf atom exp(1000)\nvariable nan atom exp(1000)-exp(1000)\n"  # per-atom inf and NaN


def cfd_peer_args(endpoint: str, result: Path, *, at: int = -1, tag: int = 1, values: Sequence[str] = ()) -> list[str]:
    args = [sys.executable, __file__, "cfd", "--endpoint", endpoint, "--interval", str(DEM_EVERY),
            "--timeout", str(PEER_TIMEOUT), "--result", str(result), "--at", str(at), "--tag", str(tag)]
    return args + [f"--set={v}" for v in values]


def run_dem(workdir: Path, text: str) -> tuple[int, str, float]:
    """liggghts-bgk on `text`: exit code, screen output, wall time (killed after twice the limit)."""
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "in.values").write_text(text)
    t0 = time.monotonic()
    p = subprocess.run([str(find_launcher()), "-in", "in.values"], cwd=workdir, env=mpi_environment(),
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, errors="replace",
                       timeout=2 * DEM_LIMIT + PEER_TIMEOUT)
    return p.returncode, p.stdout, time.monotonic() - t0


def peer_result(peer: Peer, result: Path, wait: float = 5.0) -> dict:
    """The peer's result once the code under test has ended: it must have stopped within `wait` seconds."""
    try:
        peer.out, peer.err = peer.p.communicate(timeout=wait)
    except subprocess.TimeoutExpired:
        peer.kill()
        return {"steps": None, "outcome": "still waiting", "text": f"the peer still waited {wait:g} s later"}
    assert result.exists(), f"the peer wrote no result (exit {peer.p.returncode}): {peer.err[-2000:]}"
    return json.loads(result.read_text())


def dem_deck(endpoint: str, extra: str = "", after: str = "", steps: int = DEM_STEPS, integrator: str = "") -> str:
    text = deck(n=2, positions=POSITIONS, coupling=f"every {DEM_EVERY} endpoint {endpoint} timeout {PEER_TIMEOUT:g}",
                steps=steps, dt=1e-4, dump_every=10, extra=VARIABLES + extra, after=after)
    if integrator:
        text = text.replace("fix integr all nve/sphere\n", f"fix integr all {integrator}\n")
    return text


def assert_dem_refused(rc: int, out: str, elapsed: float, result: dict, pattern: str) -> None:
    """One ERROR of fix cfd/coupling matching `pattern`, fast, no trap; the peer got its text as ABORT."""
    errors = [line for line in out.splitlines() if line.startswith("ERROR")]
    assert rc > 0 and rc != SIGFPE_EXIT, f"exit {rc}: {out[-2000:]}"
    assert "Floating point exception" not in out
    assert elapsed < DEM_LIMIT, f"took {elapsed:.1f} s: {errors}"
    assert len(errors) == 1, out[-2000:]
    prefix = "ERROR on proc 0: fix cfd/coupling (channel 0): "
    assert result["outcome"] == "abort", result
    assert re.search(pattern, result["text"]), (pattern, result["text"])
    # the ERROR line is the ABORT text (plus where it was raised)
    assert errors[0].startswith(prefix + result["text"] + " ("), (errors[0], result["text"])


# -- DEM side: what fix cfd/coupling sends ----------------------------------------------------
NOT_SENT = r"\(not sent to the CFD side\)"
SENT_FAULTS = [
    # (id, input lines that make the value, pattern of the message)
    ("position-nan", "set atom 1 x v_nan\n", rf"atom 1 at step 0: position = {NAN} 0\.003 0\.004, expected finite numbers"),
    ("velocity-nan", "set atom 2 vz v_nan\n", rf"atom 2 at step 0: velocity = 0 0 {NAN}, expected finite numbers"),
    ("velocity-inf", "set atom 1 vy v_inf\n", r"atom 1 at step 0: velocity = 0 inf 0, expected finite numbers"),
    # each component below c, the speed above it
    ("velocity-light", "set atom 2 vx 2e8 vy 2e8 vz 2e8\n",
     r"atom 2 at step 0: velocity = 2e\+08 2e\+08 2e\+08, expected finite numbers, slower than light"),
    ("radius-nan", "set atom 2 diameter v_nan\n", rf"atom 2 at step 0: radius = {NAN}, expected a radius from 1e-09 to 1 m"),
    ("parcelCount-0", "set atom 2 property/atom parcelCount 0\n",
     r"atom 2 at step 0: parcelCount = 0, expected a number > 0 and <= 1e\+20"),
    ("parcelCount-negative", "set atom 1 property/atom parcelCount -2\n",
     r"atom 1 at step 0: parcelCount = -2, expected a number > 0 and <= 1e\+20"),
    ("parcelCount-nan", "set atom 1 property/atom parcelCount v_nan\n",
     rf"atom 1 at step 0: parcelCount = {NAN}, expected a number > 0 and <= 1e\+20"),
    ("parcelCount-inf", "set atom 2 property/atom parcelCount v_inf\n",
     r"atom 2 at step 0: parcelCount = inf, expected a number > 0 and <= 1e\+20"),
    ("density-nan", "set atom 1 density v_nan\n", rf"atom 1 at step 0: density = {NAN}, expected a density > 0 and <= 1e\+05 kg/m\^3"),
    ("density-inf", "set atom 2 density v_inf\n", r"atom 2 at step 0: density = inf, expected a density > 0 and <= 1e\+05 kg/m\^3"),
]


@pytest.mark.parametrize("extra, pattern", [f[1:] for f in SENT_FAULTS], ids=[f[0] for f in SENT_FAULTS])
def test_dem_refuses_to_send_a_bad_parcel(tmp_path: Path, peers: list[Peer], ipc_base: str, extra: str,
                                          pattern: str) -> None:
    """Set before the run: the first exchange (step 0) names the atom, field and value and aborts the peer."""
    result = tmp_path / "peer.json"
    peer = Peer(cfd_peer_args(ipc_base, result))
    peers.append(peer)
    rc, out, elapsed = run_dem(tmp_path, dem_deck(ipc_base, extra=extra))
    res = peer_result(peer, result)
    assert_dem_refused(rc, out, elapsed, res, pattern + ".* " + NOT_SENT)
    assert res["steps"] == [], "the bad parcel reached the CFD side"


def test_dem_refuses_a_zero_radius(tmp_path: Path, peers: list[Peer], ipc_base: str) -> None:
    """A point particle (diameter 0; nve/sphere refuses it, so plain nve) is not a parcel."""
    result = tmp_path / "peer.json"
    peer = Peer(cfd_peer_args(ipc_base, result))
    peers.append(peer)
    rc, out, elapsed = run_dem(tmp_path, dem_deck(ipc_base, extra="set atom 1 diameter 0\n", integrator="nve"))
    res = peer_result(peer, result)
    assert_dem_refused(rc, out, elapsed, res, r"atom 1 at step 0: radius = 0, expected a radius from 1e-09 to 1 m " + NOT_SENT)


def test_dem_refuses_a_runaway_velocity_mid_run(tmp_path: Path, peers: list[Peer], ipc_base: str) -> None:
    """A velocity beyond c set between two runs: the exchange at step 20 (the first of the second run)."""
    result = tmp_path / "peer.json"
    peer = Peer(cfd_peer_args(ipc_base, result))
    peers.append(peer)
    rc, out, elapsed = run_dem(tmp_path, dem_deck(ipc_base, steps=20, after="set atom 2 vx 1e9\nrun 10\n"))
    res = peer_result(peer, result)
    assert_dem_refused(rc, out, elapsed, res, r"atom 2 at step 20: velocity = 1e\+09 0 0, expected finite numbers, "
                                              r"slower than light " + NOT_SENT)
    assert res["steps"] == [0, 10]


# -- DEM side: what fix cfd/coupling receives -------------------------------------------------
AT, BAD_TAG = 2, 2  # the answer to the third exchange (step 20), the row of atom 2 (its cell: 1)
RECEIVED_FAULTS = [
    # (value set in the answer, pattern of the message)
    ("ksl=-1", r"Ksl = -1: expected a finite number >= 0"),
    ("ksl=nan", r"Ksl = nan: expected a finite number >= 0"),
    ("ksl=inf", r"Ksl = inf: expected a finite number >= 0"),
    ("gas_velocity=nan,0,0", r"gas_velocity = nan 0 0: expected finite numbers, slower than light"),
    ("gas_velocity=0,-inf,0", r"gas_velocity = 0 -inf 0: expected finite numbers, slower than light"),
    ("gas_velocity=0,0,1e9", r"gas_velocity = 0 0 1e\+09: expected finite numbers, slower than light"),
    ("explicit_force=0,0,nan", r"explicit_force = 0 0 nan: expected finite numbers"),
    ("explicit_force=inf,0,0", r"explicit_force = inf 0 0: expected finite numbers"),
    ("cell_id=-2", r"cell_id = -2: expected -1 \(outside\) or a cell index >= 0"),
    ("cell_volume=0", r"cell_volume = 0 for cell 1: expected a finite number > 0"),
    ("cell_volume=-1e-6", r"cell_volume = -1e-06 for cell 1: expected a finite number > 0"),
    ("cell_volume=nan", r"cell_volume = nan for cell 1: expected a finite number > 0"),
    ("cell_volume=inf", r"cell_volume = inf for cell 1: expected a finite number > 0"),
]


@pytest.mark.parametrize("value, pattern", RECEIVED_FAULTS, ids=[v for v, _ in RECEIVED_FAULTS])
def test_dem_refuses_a_bad_answer(tmp_path: Path, peers: list[Peer], ipc_base: str, value: str, pattern: str) -> None:
    result = tmp_path / "peer.json"
    peer = Peer(cfd_peer_args(ipc_base, result, at=AT, tag=BAD_TAG, values=[value]))
    peers.append(peer)
    rc, out, elapsed = run_dem(tmp_path, dem_deck(ipc_base))
    res = peer_result(peer, result)
    assert_dem_refused(rc, out, elapsed, res, rf"^the CFD peer sent {pattern} for atom {BAD_TAG} at step 20$")
    assert res["steps"] == [0, 10, 20]
    # the run stops in step 20's exchange, before that step's output: the bad value was never integrated
    assert max(s for s, _ in read_dump(tmp_path / "dump.txt")) == 10


@pytest.mark.parametrize("values", [[], ["ksl=0", "cell_id=-1", "cell_volume=0"]], ids=["good", "outside-no-drag"])
def test_dem_control_runs_to_the_end(tmp_path: Path, peers: list[Peer], ipc_base: str, values: list[str]) -> None:
    """The same peer and deck with good values, and with the edge values a parcel outside the mesh gets."""
    result = tmp_path / "peer.json"
    peer = Peer(cfd_peer_args(ipc_base, result, at=AT, tag=BAD_TAG, values=values))
    peers.append(peer)
    rc, out, _ = run_dem(tmp_path, dem_deck(ipc_base))
    res = peer_result(peer, result)
    assert rc == 0 and "ERROR" not in out, out[-2000:]
    assert res == {"steps": [0, 10, 20, 30, 40], "outcome": "bye", "text": ""}
    dumps = dict(read_dump(tmp_path / "dump.txt"))
    assert sorted(dumps) == list(range(0, DEM_STEPS + 1, 10))
    # atom 2's answer at step 20 is in its per-atom data until step 30 (f_cfd[8]: cell id, [9]: cell volume)
    row = int(np.flatnonzero(dumps[20]["id"] == BAD_TAG)[0])
    assert dumps[20]["f_cfd[8]"][row] == (-1 if values else BAD_TAG - 1)
    assert dumps[20]["f_cfd[9]"][row] == (0 if values else 1e-18)
    assert dumps[30]["f_cfd[8]"][row] == BAD_TAG - 1
    for _, d in dumps.items():
        assert np.all(np.isfinite(np.column_stack([d[c] for c in ("x", "y", "z", "vx", "vy", "vz")])))


def test_dem_parcel_count_zero_without_bgk_fix_never_moves_a_parcel(tmp_path: Path, peers: list[Peer],
                                                                    ipc_base: str) -> None:
    """parcelCount 0 with fix cfd/coupling alone: the error names parcelCount before any step, no NaN position."""
    result = tmp_path / "peer.json"
    peer = Peer(cfd_peer_args(ipc_base, result))
    peers.append(peer)
    text = dem_deck(ipc_base, extra="set group all property/atom parcelCount 0\n")
    assert "bgk/collision" not in text
    rc, out, elapsed = run_dem(tmp_path, text)
    res = peer_result(peer, result)
    assert_dem_refused(rc, out, elapsed, res, r"atom [12] at step 0: parcelCount = 0, expected a number > 0 and <= 1e\+20")
    # the error comes before step 0's output: no parcel moved, no position was written
    dump = tmp_path / "dump.txt"
    assert not dump.exists() or "ITEM: TIMESTEP" not in dump.read_text()


# -- CFD side: what bgkParcelFoam receives ----------------------------------------------------
CFD_INTERVAL, CFD_DT, CFD_EXCHANGES = 100, 1e-4, 10  # the packedBed case: 2 CFD steps of 5 ms per exchange
CFD_AT, CFD_TAG = 2, 7  # the third exchange (DEM step 200), parcel 7
CFD_STEP = CFD_AT * CFD_INTERVAL


@pytest.fixture(scope="module")
def value_case(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The packedBed case with its mesh and no parcel file (the parcels come from the DEM peer)."""
    case = tmp_path_factory.mktemp("values") / "base"
    shutil.copytree(CASE, case, ignore=shutil.ignore_patterns("log.*", "postProcessing", "polyMesh", "parcels",
                                                              "[1-9]*", "0.[0-9]*"))
    assert _sh("blockMesh", case, "log.blockMesh").returncode == 0, (case / "log.blockMesh").read_text()[-2000:]
    return case


def run_cfd(base: Path, name: str, values: Sequence[str]) -> tuple[int, str, float, dict]:
    """bgkParcelFoam against the DEM peer: exit code, log, wall time of the solver, the peer's result."""
    case, endpoint = _coupled_case(base, name, timeout=PEER_TIMEOUT)
    result = case / "peer.json"
    peer = Peer([sys.executable, __file__, "dem", "--endpoint", endpoint, "--interval", str(CFD_INTERVAL),
                 "--dt", str(CFD_DT), "--exchanges", str(CFD_EXCHANGES), "--timeout", str(PEER_TIMEOUT),
                 "--result", str(result), "--at", str(CFD_AT), "--tag", str(CFD_TAG),
                 *[f"--set={v}" for v in values]])
    try:
        t0 = time.monotonic()
        r = _sh("bgkParcelFoam", case, "log.bgkParcelFoam", timeout=2 * CFD_LIMIT + PEER_TIMEOUT)
        elapsed = time.monotonic() - t0
        res = peer_result(peer, result)
    finally:
        if peer.p.poll() is None:
            peer.kill()
    return r.returncode, (case / "log.bgkParcelFoam").read_text(errors="replace"), elapsed, res


def _g(x: float) -> str:
    """A number as C's %g prints it (as the solver's messages do)."""
    return re.escape("%g" % x)


_X, _Y, _Z = (float(c) for c in dem_parcels(CFD_TAG)["position"][CFD_TAG - 1])  # parcel 7 as sent
CFD_FAULTS = [
    # (id, value set in parcel 7's row, the field and value as the message names them)
    ("position-nan", f"position=nan,{_Y!r},{_Z!r}", rf"'position' = {NAN} {_g(_Y)} {_g(_Z)}, expected finite numbers"),
    ("position-inf", f"position={_X!r},{_Y!r},inf", rf"'position' = {_g(_X)} {_g(_Y)} inf, expected finite numbers"),
    ("velocity-nan", "velocity=0,nan,0", rf"'velocity' = 0 {NAN} 0, expected finite numbers, slower than light"),
    ("velocity-inf", "velocity=0,0,-inf", r"'velocity' = 0 0 -inf, expected finite numbers, slower than light"),
    ("velocity-1e300", "velocity=1e300,0,0", r"'velocity' = 1e\+300 0 0, expected finite numbers, slower than light"),
    # each component below c, the speed above it
    ("velocity-light", "velocity=2e8,2e8,2e8",
     r"'velocity' = 2e\+08 2e\+08 2e\+08, expected finite numbers, slower than light"),
    ("radius-0", "radius=0", r"'radius' = 0, expected a radius from 1e-09 to 1 m"),
    ("radius-negative", "radius=-1.5e-4", r"'radius' = -0\.00015, expected a radius from 1e-09 to 1 m"),
    # finite, but the drag law or the volume fractions would overflow
    ("radius-huge", "radius=1e300", r"'radius' = 1e\+300, expected a radius from 1e-09 to 1 m"),
    ("radius-tiny", "radius=1e-300", r"'radius' = 1e-300, expected a radius from 1e-09 to 1 m"),
    ("radius-nan", "radius=nan", rf"'radius' = {NAN}, expected a radius from 1e-09 to 1 m"),
    ("n_p-0", "n_p=0", r"'n_p' = 0, expected a number > 0 and <= 1e\+20"),
    ("n_p-negative", "n_p=-2", r"'n_p' = -2, expected a number > 0 and <= 1e\+20"),
    ("n_p-inf", "n_p=inf", r"'n_p' = inf, expected a number > 0 and <= 1e\+20"),
    ("n_p-huge", "n_p=1e300", r"'n_p' = 1e\+300, expected a number > 0 and <= 1e\+20"),
    ("density-0", "density=0", r"'density' = 0, expected a density > 0 and <= 1e\+05 kg/m\^3"),
    ("density-negative", "density=-2500", r"'density' = -2500, expected a density > 0 and <= 1e\+05 kg/m\^3"),
    ("density-nan", "density=nan", rf"'density' = {NAN}, expected a density > 0 and <= 1e\+05 kg/m\^3"),
]


def assert_cfd_refused(rc: int, log: str, elapsed: float, res: dict, pattern: str) -> None:
    assert rc != 0 and rc != SIGFPE_EXIT, f"exit {rc}: {log[-1200:]}"
    # OpenFOAM's handler prints a stack through sigFpe::sigHandler (its start-up banner names trapFpe only)
    trapped = [line for line in log.splitlines() if "sigFpe::sigHandler" in line or
               ("Floating point exception" in line and not line.startswith("trapFpe:"))]
    assert not trapped, log[-3000:]
    assert elapsed < CFD_LIMIT, f"took {elapsed:.1f} s: {log[-2000:]}"
    assert "FOAM FATAL ERROR" in log, log[-3000:]
    assert re.search(r"DEM coupling \(zmqParcelSource, CFD rank 0\): " + pattern, log), (pattern, log[-2000:])
    assert res["outcome"] == "abort", res
    assert re.fullmatch(pattern, res["text"]), (pattern, res["text"])
    assert res["text"] in log
    assert res["steps"] == [0, CFD_INTERVAL]


@pytest.mark.openfoam
@pytest.mark.parametrize("name, value, field", CFD_FAULTS, ids=[f[0] for f in CFD_FAULTS])
def test_cfd_refuses_a_bad_parcel(value_case: Path, name: str, value: str, field: str) -> None:
    rc, log, elapsed, res = run_cfd(value_case, name, [value])
    assert_cfd_refused(rc, log, elapsed, res, rf"channel 0: parcel {CFD_TAG} at step {CFD_STEP}: {field}")


@pytest.mark.openfoam
def test_cfd_refuses_a_negative_tag(value_case: Path) -> None:
    rc, log, elapsed, res = run_cfd(value_case, "tag_negative", ["tag=-1"])
    assert_cfd_refused(rc, log, elapsed, res, rf"channel 0: tag -1 at step {CFD_STEP} does not fit a label >= 0")


@pytest.mark.openfoam
def test_cfd_control_runs_to_the_end(value_case: Path) -> None:
    """The same DEM peer with good values: all exchanges answered, the solver ends normally."""
    rc, log, _, res = run_cfd(value_case, "good", [])
    assert rc == 0, log[-3000:]
    assert res == {"steps": [k * CFD_INTERVAL for k in range(CFD_EXCHANGES)], "outcome": "done", "text": ""}
    assert "FOAM FATAL" not in log and "End" in log
