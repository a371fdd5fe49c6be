"""fix cfd/coupling against fake CFD peers, over real sockets between real processes.

The CFD side is either this file run as a script (a Python peer built from
bgk_coupling that answers a uniform gas: given Ksl or response time, u_f and
explicit force, and logs every request) or the C++ ``bgk-coupling-peer``.

Analytic reference, per physical particle: m dv/dt = Ksl (u_f - v) + F, so
v(t) = v_inf + (v0 - v_inf) exp(-t/tau), tau = m/Ksl, v_inf = u_f + F/Ksl.
"""

from __future__ import annotations

import argparse
import json
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest

from bgkcfd import LiggghtsError, read_dump, read_thermo, run_liggghts
from bgkcfd._scene import dump_commands

REPO = Path(__file__).resolve().parents[1]
PEER_TIMEOUT = 30.0  # s; no process may live longer
RADIUS, DENSITY = 1e-4, 2500.0
MASS = DENSITY * 4.0 / 3.0 * np.pi * RADIUS**3


# -- the Python CFD peer (run as: python test_fix_cfd_coupling.py --endpoint ...) ---------
def peer_main(argv: list[str]) -> int:
    import bgk_coupling as bc

    p = argparse.ArgumentParser()
    p.add_argument("--endpoint", required=True)
    p.add_argument("--dem-ranks", type=int, default=1)
    p.add_argument("--interval", type=int, required=True)
    p.add_argument("--timeout", type=float, default=10.0)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--ksl", type=float, help="Ksl per physical particle [kg/s]")
    g.add_argument("--tau", type=float, help="response time m/Ksl [s], m from radius and density")
    p.add_argument("--uf", default="0,0,0", help="gas velocity x,y,z [m/s]")
    p.add_argument("--fexp", default="0,0,0", help="explicit force per physical particle x,y,z [N]")
    p.add_argument("--log", required=True, help="JSON lines: one per request")
    p.add_argument("--bye-after", type=int, default=-1, help="answer this many requests, then say BYE")
    a = p.parse_args(argv)
    uf = np.array([float(w) for w in a.uf.split(",")])
    fexp = np.array([float(w) for w in a.fexp.split(",")])

    chans = []
    try:
        for c in range(a.dem_ranks):
            t = bc.ZmqTransport(bc.channel_endpoint(a.endpoint, c), bind=True)
            chans.append(bc.Channel(t, role="cfd", channel=c, dem_ranks=a.dem_ranks, cfd_ranks=1, cfd_rank=0,
                                    coupling_interval=a.interval, timeout=a.timeout,
                                    software="test_fix_cfd_coupling peer"))
        for ch in chans:
            ch.handshake()
        with open(a.log, "w") as log:
            open_chans = list(chans)
            while open_chans:
                for ch in list(open_chans):
                    req = ch.recv_parcels()
                    if req is None:
                        open_chans.remove(ch)
                        continue
                    if a.bye_after >= 0 and req.step // a.interval >= a.bye_after:
                        ch.close()
                        open_chans.remove(ch)
                        continue
                    r = req.arrays
                    n = r["tag"].size
                    # the protocol carries parcel totals: n_p times the per-particle values
                    if a.tau is not None:
                        ksl = r["n_p"] * r["density"] * 4.0 / 3.0 * np.pi * r["radius"] ** 3 / a.tau
                    else:
                        ksl = r["n_p"] * a.ksl
                    log.write(json.dumps({"channel": ch.channel, "step": req.step, "time": req.time,
                                          "tag": r["tag"].tolist(), "position": r["position"].tolist(),
                                          "velocity": r["velocity"].tolist(), "radius": r["radius"].tolist(),
                                          "n_p": r["n_p"].tolist(), "density": r["density"].tolist()}) + "\n")
                    log.flush()
                    ch.send_parcels(req.step, req.time, {
                        "tag": r["tag"],
                        "ksl": ksl.astype(np.float64),
                        "gas_velocity": np.tile(uf, (n, 1)),
                        "explicit_force": r["n_p"][:, None] * np.tile(fexp, (n, 1)),
                        "cell_id": (r["tag"] * 10 + ch.channel).astype(np.int64),
                        "cell_volume": np.full(n, 1e-6),
                    })
        for ch in chans:
            ch.close()  # BYE unless closed already
    except bc.CouplingError as exc:
        for ch in chans:
            ch.abort(str(exc))
        print(f"peer error: {exc}", file=sys.stderr)
        return 1
    return 0


# -- helpers ------------------------------------------------------------------------------
def free_tcp_port(count: int = 1) -> int:
    """A base port with `count` free ports after it (checked once)."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            base = int(s.getsockname()[1])
        if base + count >= 65535:
            continue
        try:
            for k in range(1, count):
                with socket.socket() as s:
                    s.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
    raise RuntimeError("no free TCP ports")


@pytest.fixture
def ipc_base() -> Iterator[str]:
    d = tempfile.mkdtemp(prefix="cfdc-")  # short: ipc paths are limited to ~100 characters
    yield f"ipc://{d}/ch{{channel}}"
    shutil.rmtree(d, ignore_errors=True)


class Peer:
    """A CFD peer subprocess that is always reaped."""

    def __init__(self, args: list[str]) -> None:
        self.p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.out = self.err = ""

    def wait(self, timeout: float = PEER_TIMEOUT) -> int:
        try:
            self.out, self.err = self.p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(f"peer {self.p.args} still running after {timeout} s")
        return self.p.returncode

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
        self.out, self.err = self.p.communicate(timeout=5)


@pytest.fixture
def peers() -> Iterator[list[Peer]]:
    started: list[Peer] = []
    yield started
    for pr in started:
        if pr.p.poll() is None:
            pr.kill()


def py_peer(peers: list[Peer], endpoint: str, log: Path, *, interval: int, **kw: object) -> Peer:
    args = [sys.executable, __file__, "--endpoint", endpoint, "--interval", str(interval), "--log", str(log)]
    for k, v in kw.items():
        flag = "--" + k.replace("_", "-")
        args += [flag, ",".join(map(repr, map(float, v)))] if isinstance(v, (list, tuple)) else [flag, str(v)]
    pr = Peer(args)
    peers.append(pr)
    return pr


@pytest.fixture(scope="session")
def cpp_peer() -> Path:
    out = subprocess.run(["bash", str(REPO / "coupling" / "build.sh")], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    exe = Path(out.stdout.strip().splitlines()[-1]) / "bgk-coupling-peer"
    assert exe.is_file()
    return exe


def read_log(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def deck(*, n: int = 1, positions: np.ndarray | None = None, velocities: np.ndarray | None = None,
         coupling: str, steps: int, dt: float, dump_every: int = 1, extra: str = "", after: str = "",
         parcel_count: float | None = 3.0, thermo_every: int = 1) -> str:
    """A periodic box with `n` parcels, fix cfd/coupling `coupling` and nve/sphere."""
    if positions is None:
        rng = np.random.default_rng(7)
        positions = 0.001 + 0.008 * rng.random((n, 3))
    if velocities is None:
        velocities = np.zeros((n, 3))
    lines = [
        "atom_style granular", "atom_modify map array sort 1000 0.001", "boundary p p p", "newton off",
        "communicate single vel yes", "units si", "region box block 0 0.01 0 0.01 0 0.01 units box",
        "create_box 1 box", "neighbor 0.001 bin", "neigh_modify delay 0", "pair_style none",
    ]
    lines += [f"create_atoms 1 single {x!r} {y!r} {z!r} units box" for x, y, z in positions.tolist()]
    lines.append(f"set group all diameter {2 * RADIUS!r} density {DENSITY!r}")
    for i, (vx, vy, vz) in enumerate(velocities.tolist()):
        lines.append(f"set atom {i + 1} vx {vx!r} vy {vy!r} vz {vz!r}")
    if parcel_count is not None:
        lines.append("fix pc all property/atom parcelCount scalar yes no no 1")
        lines.append("run 0")
        lines.append(f"set group all property/atom parcelCount {parcel_count!r}")
    text = "\n".join(lines) + "\n" + extra
    text += f"fix cfd all cfd/coupling {coupling}\n"
    text += "fix integr all nve/sphere\n"
    text += f"timestep {dt!r}\n"
    text += "compute vt all reduce sum vx\n"
    text += "thermo_style custom step atoms " + " ".join(f"f_cfd[{k}]" for k in range(1, 11)) + "\n"
    text += "thermo_modify format float %.17g\n"
    text += f"thermo {thermo_every}\n"
    cols = ["id", "x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz", "mass"] + [f"f_cfd[{k}]" for k in range(1, 10)]
    if dump_every:
        text += dump_commands("d", dump_every, "dump.txt", cols)
    text += f"run {steps}\n" + after
    return text


def run_deck(workdir: Path, text: str, *, nprocs: int = 1, timeout: float = 60.0):
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "in.cfd").write_text(text)
    return run_liggghts(workdir / "in.cfd", nprocs=nprocs, timeout=timeout)


def velocities(dumps: list[tuple[int, dict[str, np.ndarray]]]) -> tuple[np.ndarray, np.ndarray]:
    steps = np.array([s for s, _ in dumps])
    v = np.array([np.stack([d["vx"], d["vy"], d["vz"]], axis=1) for _, d in dumps])
    return steps, v


# -- (a) analytic relaxation -------------------------------------------------------------
UF = np.array([0.5, -0.2, 0.1])


def test_stiff_drag_reaches_gas_velocity_without_overshoot(tmp_path: Path, peers: list[Peer], ipc_base: str) -> None:
    """m/Ksl = dt/100: the parcel locks onto u_f, monotonically, never beyond it."""
    dt = 1e-4
    peer = py_peer(peers, ipc_base, tmp_path / "peer.jsonl", interval=5, tau=dt / 100, uf=UF.tolist())
    run_deck(tmp_path, deck(n=3, coupling=f"every 5 endpoint {ipc_base} timeout 10", steps=40, dt=dt))
    assert peer.wait() == 0, peer.err
    steps, v = velocities(read_dump(tmp_path / "dump.txt"))
    assert steps.tolist() == list(range(41))
    dev = (v - UF) / UF  # > 0 before, < 0 past the target, per component
    assert np.all(dev <= 1e-12), "overshoot past u_f"
    assert np.all(np.diff(dev, axis=0) >= -1e-12), "not monotonic"
    # the first half kick takes 1 - exp(-50) of the way, the next full step all of it
    np.testing.assert_allclose(v[1], np.broadcast_to(UF, v[1].shape), rtol=1e-12)
    np.testing.assert_allclose(v[-1], np.broadcast_to(UF, v[-1].shape), rtol=1e-12)
    # exchanges at steps 0, 5, ..., 35 carried the DEM velocities; the one of the
    # run's last step (40) is deferred to a next run, which does not come
    log = read_log(tmp_path / "peer.jsonl")
    assert [e["step"] for e in log] == list(range(0, 40, 5))
    np.testing.assert_allclose(log[0]["velocity"], np.zeros((3, 3)))
    np.testing.assert_allclose(log[-1]["velocity"], np.tile(UF, (3, 1)), rtol=1e-12)


def slow_drag_run(workdir: Path, peers: list[Peer], endpoint: str, dt: float, tau: float, fexp: np.ndarray,
                  v0: np.ndarray, t_end: float) -> tuple[list, float]:
    """One parcel relaxing with response time tau; returns dumps and max |v - exact| / |v0 - v_inf|."""
    ksl = MASS / tau
    steps = int(round(t_end / dt))
    peer = py_peer(peers, endpoint, workdir / "peer.jsonl", interval=10, ksl=ksl, uf=UF.tolist(), fexp=fexp.tolist())
    run_deck(workdir, deck(n=1, velocities=v0[None], coupling=f"every 10 endpoint {endpoint}", steps=steps, dt=dt,
                           dump_every=10))
    assert peer.wait() == 0, peer.err
    dumps = read_dump(workdir / "dump.txt")
    s, v = velocities(dumps)
    t = s * dt
    v_inf = UF + fexp / ksl
    exact = v_inf + (v0 - v_inf) * np.exp(-t / tau)[:, None]
    return dumps, float(np.abs(v[:, 0] - exact).max() / np.abs(v0 - v_inf).max())


def test_slow_drag_matches_exponential_to_second_order(tmp_path: Path, peers: list[Peer], ipc_base: str) -> None:
    """m/Ksl = 100 dt: v(t) is the analytic exponential; halving dt quarters the error."""
    dt = 1e-4
    tau = 100 * dt
    fexp = np.array([0.0, 0.0, -MASS * 9.81])  # e.g. gravity minus buoyancy, per particle
    ksl = MASS / tau
    v0 = np.array([-0.3, 0.4, 0.0])
    dumps, err = slow_drag_run(tmp_path / "dt", peers, ipc_base, dt, tau, fexp, v0, 0.04)
    _, err_coarse = slow_drag_run(tmp_path / "2dt", peers, ipc_base.replace("ch{", "coarse{"), 2 * dt, tau, fexp,
                                  v0, 0.04)
    # full-step velocities deviate by (h^2/8) |v - v_inf| locally, h = dt/tau = 0.01
    assert 0.5e-5 < err < 2e-5, err
    assert 3.5 < err_coarse / err < 4.5, (err_coarse, err)
    # positions follow the integral of the exact velocity (mid-step velocities are exact)
    t = np.array([s for s, _ in dumps]) * dt
    v_inf = UF + fexp / ksl
    x = np.array([[d["x"][0], d["y"][0], d["z"][0]] for _, d in dumps])
    x_exact = x[0] + v_inf * t[:, None] + tau * (v0 - v_inf) * (1 - np.exp(-t / tau))[:, None]
    span = 0.01  # periodic box
    dx = (x - x_exact + span / 2) % span - span / 2
    assert np.abs(dx).max() < 1e-4 * np.abs(v0 - v_inf).max() * t[-1]
    # the per-atom array holds the peer's answer; the sent data are the parcel's
    last = dumps[-1][1]
    np.testing.assert_allclose([last[f"f_cfd[{k}]"][0] for k in range(1, 10)],
                               [ksl, *UF, *fexp, 1 * 10 + 0, 1e-6], rtol=1e-14)
    log = read_log(tmp_path / "dt" / "peer.jsonl")
    assert len(log) == 40 and log[0]["tag"] == [1]  # the last step's exchange is deferred
    np.testing.assert_allclose(log[0]["radius"], [RADIUS], rtol=1e-14)
    np.testing.assert_allclose(log[0]["density"], [DENSITY], rtol=1e-12)
    assert log[0]["n_p"] == [3.0]
    np.testing.assert_allclose(log[0]["velocity"], v0[None])
    by_step = {s: d for s, d in dumps}
    for e in log[1:]:
        np.testing.assert_allclose(e["velocity"][0], [by_step[e["step"]][c][0] for c in ("vx", "vy", "vz")],
                                   rtol=1e-15)
        np.testing.assert_allclose(e["time"], e["step"] * dt, rtol=1e-12)


def test_terminal_velocity_and_global_forces(tmp_path: Path, peers: list[Peer], ipc_base: str) -> None:
    """Gravity (fix gravity, defined before) + drag: terminal velocity u_f + m g / Ksl;
    the global drag then balances gravity on all N_p particles."""
    dt = 1e-4
    tau = 5 * dt  # stiff enough to reach the terminal velocity in 400 steps
    g = 9.81
    peer = py_peer(peers, ipc_base, tmp_path / "peer.jsonl", interval=20, tau=tau, uf=UF.tolist())
    run_deck(tmp_path, deck(n=4, coupling=f"every 20 endpoint {ipc_base}", steps=400, dt=dt, dump_every=400,
                            extra="fix grav all gravity 9.81 vector 0 0 -1\n", parcel_count=7.0))
    assert peer.wait() == 0, peer.err
    _, v = velocities(read_dump(tmp_path / "dump.txt"))
    np.testing.assert_allclose(v[-1], np.tile(UF + np.array([0, 0, -g * tau]), (4, 1)), rtol=1e-9, atol=1e-12)
    th = read_thermo(tmp_path / "log.liggghts")[-1]
    assert th["cfd[1]"][-1] == 20  # exchanges at 0, 20, ..., 380 (400: deferred)
    drag = np.array([th[f"cfd[{k}]"][-1] for k in (2, 3, 4)])
    np.testing.assert_allclose(drag, [0, 0, 4 * 7.0 * MASS * g], rtol=1e-7, atol=1e-15)
    assert th["cfd[9]"][-1] == 4 and th["cfd[10]"][-1] == 0
    assert np.all(np.diff(th["cfd[8]"]) >= 0) and th["cfd[8]"][-1] > 0


def test_handshake_interval_mismatch(tmp_path: Path, peers: list[Peer], ipc_base: str) -> None:
    peer = py_peer(peers, ipc_base, tmp_path / "peer.jsonl", interval=7, ksl=1e-6)
    with pytest.raises(LiggghtsError) as err:
        run_deck(tmp_path, deck(coupling=f"every 5 endpoint {ipc_base} timeout 5", steps=10, dt=1e-4))
    assert "coupling_interval" in err.value.message and "fix cfd/coupling" in err.value.message
    assert "handshake" in err.value.message
    assert peer.wait() == 1


# -- (b) record, then replay without a peer ------------------------------------------------
def test_record_then_replay_gives_identical_trajectories(tmp_path: Path, peers: list[Peer], ipc_base: str) -> None:
    dt = 1e-4
    rec = tmp_path / "rec"
    peer = py_peer(peers, ipc_base, tmp_path / "peer.jsonl", interval=4, tau=3 * dt, uf=UF.tolist(),
                   fexp=[1e-9, 0, 0])
    v0 = np.random.default_rng(3).uniform(-1, 1, (5, 3))
    run_deck(tmp_path / "live", deck(n=5, velocities=v0, coupling=f"every 4 endpoint {ipc_base} transport record {rec}",
                                     steps=30, dt=dt))
    assert peer.wait() == 0, peer.err
    files = sorted(p.relative_to(rec).as_posix() for p in rec.rglob("*.bgkc"))
    assert files[0] == "channel-0000/cfd/00000000.bgkc" and len(files) == 2 * (1 + 8) + 1  # + BYE
    run_deck(tmp_path / "replay", deck(n=5, velocities=v0, coupling=f"every 4 transport replay {rec}", steps=30,
                                       dt=dt))
    live = read_dump(tmp_path / "live" / "dump.txt")
    again = read_dump(tmp_path / "replay" / "dump.txt")
    assert len(live) == len(again) == 31
    for (s0, a), (s1, b) in zip(live, again):
        assert s0 == s1
        for c in a:
            np.testing.assert_array_equal(a[c], b[c], err_msg=f"step {s0} column {c}")
    # the motion is not trivial: velocities changed
    assert np.abs(live[-1][1]["vx"] - v0[:, 0]).max() > 0.1
    # a replay of a different run is refused, naming the recording
    with pytest.raises(LiggghtsError) as err:
        run_deck(tmp_path / "bad", deck(n=5, velocities=v0, coupling=f"every 4 transport replay {rec}", steps=40,
                                        dt=dt))
    assert "replay of" in err.value.message and "replay diverges" in err.value.message
    assert "sent DEM_TO_CFD step 32" in err.value.message and "recording has BYE step 28" in err.value.message


# -- (d) insertion and deletion between exchanges ------------------------------------------
def test_insertion_and_deletion_between_exchanges(tmp_path: Path, peers: list[Peer], ipc_base: str) -> None:
    dt = 1e-4
    peer = py_peer(peers, ipc_base, tmp_path / "peer.jsonl", interval=10, tau=dt / 10, uf=UF.tolist())
    pos = np.array([[0.002, 0.002, 0.002], [0.004, 0.004, 0.004], [0.006, 0.006, 0.006], [0.008, 0.008, 0.008]])
    text = deck(n=4, positions=pos, coupling=f"every 10 endpoint {ipc_base}", steps=13, dt=dt)
    text += "group gone id 2\ndelete_atoms group gone compress no\n"
    text += "create_atoms 1 single 0.005 0.001 0.009 units box\n"
    text += f"set atom 5 diameter {2 * RADIUS!r} density {DENSITY!r} vx 0 vy 0 vz 0\n"
    text += "run 4\nrun 10\n"
    run_deck(tmp_path, text)
    assert peer.wait() == 0, peer.err
    log = read_log(tmp_path / "peer.jsonl")
    assert [e["step"] for e in log] == [0, 10, 20]  # no extra exchange at the runs' setups
    assert [sorted(e["tag"]) for e in log] == [[1, 2, 3, 4], [1, 2, 3, 4], [1, 3, 4, 5]]
    dumps = dict(read_dump(tmp_path / "dump.txt"))
    # after the deletion at step 13: parcels 1, 3, 4 keep their data, the new parcel 5 has none
    d = dumps[14]
    assert d["id"].tolist() == [1, 3, 4, 5]
    np.testing.assert_allclose(d["f_cfd[1]"][:3], MASS / (dt / 10), rtol=1e-12)
    assert d["f_cfd[8]"].tolist() == [10, 30, 40, -1]
    assert d["f_cfd[1]"][3] == 0 and d["f_cfd[9]"][3] == 0
    np.testing.assert_allclose(d["vx"][:3], UF[0], rtol=1e-12)
    assert d["vx"][3] == 0  # no force on it until the next exchange
    assert dumps[20]["vx"][3] == 0
    # from the exchange at step 20 on it is coupled too
    assert dumps[21]["f_cfd[8]"].tolist() == [10, 30, 40, 50]
    assert 0 < dumps[21]["vx"][3] < UF[0]
    np.testing.assert_allclose(dumps[24]["vx"], UF[0], rtol=1e-12)


# -- (e) two DEM ranks, one channel each -----------------------------------------------------
def test_two_ranks_each_with_own_channel(tmp_path: Path, peers: list[Peer]) -> None:
    dt = 1e-4
    port = free_tcp_port(2)
    ep = f"tcp://127.0.0.1:{port}"
    peer = py_peer(peers, ep, tmp_path / "peer.jsonl", interval=5, dem_ranks=2, tau=dt / 100, uf=UF.tolist())
    rng = np.random.default_rng(5)
    pos = np.column_stack([0.001 + 0.008 * rng.random(12), 0.001 + 0.008 * rng.random(12),
                           0.001 + 0.008 * rng.random(12)])
    run_deck(tmp_path, deck(n=12, positions=pos, coupling=f"every 5 endpoint {ep}", steps=20, dt=dt, dump_every=20),
             nprocs=2)
    assert peer.wait() == 0, peer.err
    log = read_log(tmp_path / "peer.jsonl")
    by_channel = {c: [e for e in log if e["channel"] == c] for c in (0, 1)}
    assert [e["step"] for e in by_channel[0]] == [e["step"] for e in by_channel[1]] == [0, 5, 10, 15]
    for k in range(4):
        a, b = (set(by_channel[c][k]["tag"]) for c in (0, 1))
        assert a and b and not (a & b) and a | b == set(range(1, 13)), "each parcel on exactly one channel"
        # each channel carries the parcels of its rank's half of the box
        xa = np.array(by_channel[0][k]["position"])
        xb = np.array(by_channel[1][k]["position"])
        assert any(xa[:, d].max() <= xb[:, d].min() for d in range(3)), "channels do not follow the decomposition"
    dumps = read_dump(tmp_path / "dump.txt")
    _, v = velocities(dumps)
    np.testing.assert_allclose(v[-1], np.tile(UF, (12, 1)), rtol=1e-12)
    th = read_thermo(tmp_path / "log.liggghts")[-1]
    assert th["cfd[9]"][-1] == 12


if __name__ == "__main__":
    sys.exit(peer_main(sys.argv[1:]))
