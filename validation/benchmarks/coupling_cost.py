"""Cost of one coupling exchange per parcel next to a DEM step per parcel.

    python validation/benchmarks/coupling_cost.py [--parcels 20000] [--windows 20]

A coupled LIGGGHTS + bgkParcelFoam run (the settling case's templates, with
parcels on a lattice, no contacts, exchange every DEM step) and, in the same
session, the same DEM run without coupling. Reported per parcel:

* exchange: wall time the DEM spends in exchanges (fix cfd/coupling's f_ID[8]:
  serialize, send, the CFD side's receive + locate + volume fraction + drag
  + answer, one PIMPLE step on a tiny mesh, receive), per exchange;
* DEM step: loop time of the uncoupled run (nve/sphere, no contacts) per step.

Writes coupling_cost.json next to this script.
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from bgkcfd import read_thermo, run_coupled, run_liggghts
from bgkcfd.cases import settling

HERE = Path(__file__).resolve().parent
CASE = HERE.parents[1] / "cases" / "settling"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parcels", type=int, default=20000)
    p.add_argument("--windows", type=int, default=20)
    p.add_argument("--out", default=str(HERE / "coupling_cost"), help="prefix of the JSON file")
    a = p.parse_args()
    side = round(a.parcels ** (1 / 3))
    spacing = 2e-4
    width = side * spacing * 2  # parcels fill the middle half of the column
    v = dict(settling.VARIANTS["stokes"], width=width, height=width, cells=(4, 4, 4), interval=1,
             dem_dt=1e-5, cfd_dt=1e-5, end=a.windows * 1e-5)
    tmp = Path(tempfile.mkdtemp(prefix="coupling-cost-"))
    run_dir = tmp / "coupled"
    settling._write_variant(CASE, run_dir, v, seed=15485863)
    lo, hi = 0.25 * width + spacing / 2, 0.75 * width
    lattice = (f"lattice sc {spacing!r}\nregion lat block {lo!r} {hi!r} {lo!r} {hi!r} {lo!r} {hi!r} units box\n"
               "create_atoms 1 region lat units box\n")
    (run_dir / "dem" / "parcels.in").write_text(lattice)
    run_coupled(run_dir, progress=None)
    th = read_thermo(run_dir / "dem" / "log.liggghts")[-1]
    log = (run_dir / "dem" / "log.liggghts").read_text()
    n = int(re.findall(r"with (\d+) atoms", log)[-1])
    exchanges = th["cfd[1]"][-1]
    exchange_s = th["cfd[8]"][-1]

    # the same DEM run without coupling (no fix cfd/coupling), same machine and session
    plain = tmp / "plain"
    shutil.copytree(run_dir / "dem", plain)
    deck = (plain / "in.dem").read_text()
    deck = re.sub(r"^fix cfd .*$", "", deck, flags=re.M).replace("f_cfd[1] f_cfd[4] f_cfd[8]", "")
    deck = re.sub(r"^dump .*$|^dump_modify .*$", "", deck, flags=re.M)
    (plain / "in.dem").write_text(deck)
    steps = 2000
    out = run_liggghts(plain / "in.dem", variables={"endpoint": "none", "interval": "1", "timeout": "1",
                                                   "dt": "1e-5", "steps": str(steps), "d": str(v["d"]),
                                                   "rho": str(v["rho"]), "height": str(width),
                                                   "width": str(width), "np": "1"}).output
    loop = float(re.findall(r"Loop time of ([0-9.eE+-]+) on", out)[-1])
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo"], capture_output=True, text=True)
    result = {
        "command": f"python validation/benchmarks/coupling_cost.py --parcels {a.parcels} --windows {a.windows}",
        "machine": platform.node(), "cpu": cpu.stdout.split(":")[-1].strip(),
        "parcels": n, "exchanges": int(exchanges), "cfd_cells": 64, "ranks": {"dem": 1, "cfd": 1},
        "exchange_ns_per_parcel": exchange_s / (exchanges * n) * 1e9,
        "dem_step_ns_per_parcel": loop / (steps * n) * 1e9,
    }
    result["ratio"] = result["exchange_ns_per_parcel"] / result["dem_step_ns_per_parcel"]
    Path(a.out + ".json").write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
