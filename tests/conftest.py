"""Shared fixtures: running scenes through the real liggghts-bgk launcher."""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from bgkcfd import ParcelScene, find_launcher, read_dump, read_thermo, run_liggghts
from bgkcfd._scene import dump_commands, property_columns


def pytest_report_header(config: pytest.Config) -> list[str]:
    lines = [f"python {platform.python_version()}"]
    for pkg in ("numpy", "pyvista", "vtk", "matplotlib", "pyzmq"):
        try:
            lines.append(f"{pkg} {metadata.version(pkg)}")
        except metadata.PackageNotFoundError:
            pass
    for deb in ("liggghts", "openfoam", "libopenmpi-dev", "libzmq3-dev"):
        out = subprocess.run(["dpkg-query", "-W", "-f=${Version}", deb], capture_output=True, text=True)
        if out.returncode == 0:
            lines.append(f"debian {deb} {out.stdout}")
    return ["versions: " + ", ".join(lines)]


@pytest.fixture(scope="session")
def launcher() -> Path:
    return find_launcher()


def thermo_names(fix_id: str, nspecies: int) -> list[str]:
    """Thermo keywords of every global value of fix bgk/collision."""
    return [f"f_{fix_id}[{k + 1}]" for k in range(nspecies + 8)]


class SceneRun:
    """Result of `run_scene`: thermo columns and per-step dumps."""

    def __init__(self, workdir: Path, nspecies: int, thermal: bool, output: str):
        self.workdir = workdir
        self.output = output
        blocks = read_thermo(workdir / "log.liggghts")
        self.thermo = blocks[-1]
        self.nspecies = nspecies
        self.thermal = thermal
        self.dumps = read_dump(workdir / "dump.txt") if (workdir / "dump.txt").exists() else []

    def globals(self) -> dict[str, np.ndarray]:
        """Named global values of the fix over the thermo rows."""
        ns = self.nspecies
        cols = [self.thermo[name[2:]] for name in thermo_names("bgk", ns)]  # header drops "f_"
        return {
            "film": np.array(cols[:ns]).T if ns else np.zeros((len(cols[0]), 0)),
            "momentum": np.array(cols[ns : ns + 3]).T,
            "enthalpy": cols[ns + 3],
            "fluct": cols[ns + 4],
            "sigma": cols[ns + 5],
            "cells": cols[ns + 6],
            "mass": cols[ns + 7],
        }


def run_scene(
    workdir: Path,
    scene: ParcelScene,
    fix_args: str,
    *,
    steps: int,
    dt: float = 1e-5,
    integrate: bool = False,
    dump_every: int = 0,
    thermo_every: int = 1,
    nprocs: int = 1,
    extra: str = "",
    after: str = "",
) -> SceneRun:
    """Run `scene` with `fix bgk all bgk/collision <fix_args>` for `steps` steps."""
    ns, thermal = scene.nspecies, scene.film_temp is not None
    text = scene.commands(workdir)
    text += extra
    text += f"fix bgk all bgk/collision {fix_args}\n"
    if integrate:
        text += "fix integr all nve/sphere\n"
    text += f"timestep {float(dt)!r}\n"
    text += "thermo_style custom step " + " ".join(thermo_names("bgk", ns)) + "\n"
    text += "thermo_modify format float %.17g\n"
    text += f"thermo {thermo_every}\n"
    if dump_every:
        cols = ["id", "x", "y", "z", "vx", "vy", "vz", "mass", "radius"] + property_columns(ns, thermal)
        cols += [f"f_bgk[{k}]" for k in range(1, 6)]
        text += dump_commands("d", dump_every, "dump.txt", cols)
    text += f"run {steps}\n" + after
    (workdir / "in.scene").write_text(text)
    run = run_liggghts(workdir / "in.scene", nprocs=nprocs)
    return SceneRun(workdir, ns, thermal, run.output)


def dump_film(snapshot: dict[str, np.ndarray], nspecies: int) -> np.ndarray:
    if nspecies == 0:
        return np.zeros((len(snapshot["id"]), 0))
    if nspecies == 1:
        return snapshot["f_mf"][:, None]
    return np.stack([snapshot[f"f_mf[{k + 1}]"] for k in range(nspecies)], axis=1)
