"""cases/settling: parcels settling in still gas reach the drag law's terminal velocity.

Variants (one coupled LIGGGHTS + bgkParcelFoam run each, in ``output/<name>``; results in
``output/results``, or ``results/`` with ``--write-results``):

* ``stokes``    one 5 um parcel, Re ~ 6e-4: against Stokes' law and the law itself;
* ``finite-re`` one 150 um parcel, Re ~ 10: against the drag law's own terminal velocity;
* ``cloud``     a dilute cloud of 100 parcels of N_p = 100 (theta_p ~ 3e-6).

Measured: the slip velocity v - u_f at the end (u_f: gas velocity at the parcel
sent by the CFD side), against the terminal slip s of the law at the parcel's
gas fraction: beta_hat(alpha, s) s = (rho_p - rho_f) g, where the solver's
Ksl per particle is V_p beta_hat (openfoam-solver/README.md, "Drag").
"""

from __future__ import annotations

import json
import math
import re
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .._coupled import run_coupled
from .._liggghts import read_dump, read_thermo
from .._machine import provenance
from .._report import _command, _commit, _e, _g, _load, _machine, _pct, _table, _tree, write_blocks
from ._common import BUILT_IN, TEMPLATE_IGNORE, CaseInfo, RunOptions, load_scene, require_run, results_dir

# the built-in case: its README shows the committed results (block settling-results)
CASE_DIR = BUILT_IN / "settling"
README = CASE_DIR / "README.md"

# the scenes of the variants: cases/settling/scene.toml
SCENE = load_scene("settling")
G = SCENE["gas"]["gravity"]
RHO_F, NU = SCENE["gas"]["density"], SCENE["gas"]["nu"]
MU = RHO_F * NU

VARIANTS: dict[str, dict[str, Any]] = {name: dict(v) for name, v in SCENE["variants"].items()}


def beta_hat(law: str, alpha: float, slip: float, d: float) -> float:
    """Ksl per unit particle volume, beta/(1 - alpha), as in lib/dragModels/dragModels.C."""
    re_p = alpha * RHO_F * slip * d / MU
    if law in ("WenYu", "Gidaspow"):  # Gidaspow is Wen-Yu above its switch (dilute here)
        cd_re = 24.0 * (1.0 + 0.15 * re_p**0.687) if re_p < 1000 else 0.44 * re_p
        return 0.75 * cd_re * MU / d**2 * alpha**-2.65
    if law == "DiFelice":
        sqrt_cd_re = 0.63 * math.sqrt(re_p) + 4.8
        chi = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(max(re_p, 1e-300))) ** 2)
        return 0.75 * sqrt_cd_re**2 * MU / d**2 * alpha ** (1.0 - chi)
    raise ValueError(f"drag law '{law}': expected WenYu, Gidaspow or DiFelice")


def terminal_slip(law: str, alpha: float, d: float, rho_p: float) -> float:
    """Slip s with beta_hat(alpha, s) s = (rho_p - rho_f) g, by bisection."""
    target = (rho_p - RHO_F) * G
    lo, hi = 0.0, 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if beta_hat(law, alpha, mid, d) * mid < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _write_variant(case_dir: Path, run_dir: Path, v: dict[str, Any], seed: int) -> None:
    if run_dir.exists():
        shutil.rmtree(run_dir)
    shutil.copytree(case_dir, run_dir, ignore=TEMPLATE_IGNORE)
    cfd = run_dir / "cfd"
    w, h, (nx, ny, nz) = v["width"], v["height"], v["cells"]
    (cfd / "system" / "blockMeshDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object blockMeshDict; }\n"
        f"vertices ((0 0 0) ({w} 0 0) ({w} {w} 0) (0 {w} 0) (0 0 {h}) ({w} 0 {h}) ({w} {w} {h}) (0 {w} {h}));\n"
        f"blocks (hex (0 1 2 3 4 5 6 7) ({nx} {ny} {nz}) simpleGrading (1 1 1));\n"
        "boundary (\n  inlet { type patch; faces ((0 3 2 1)); }\n  outlet { type patch; faces ((4 5 6 7)); }\n"
        "  walls { type wall; faces ((0 1 5 4) (1 2 6 5) (2 3 7 6) (3 0 4 7)); }\n);\n")
    (cfd / "system" / "controlDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object controlDict; }\n"
        "application bgkParcelFoam;\nstartFrom startTime;\nstartTime 0;\nstopAt endTime;\n"
        f"endTime {v['end']};\ndeltaT {v['cfd_dt']};\nwriteControl runTime;\nwriteInterval {v['end']};\n"
        "purgeWrite 0;\nwriteFormat ascii;\nwritePrecision 10;\nwriteCompression off;\ntimeFormat general;\n"
        "timePrecision 6;\nrunTimeModifiable false;\nadjustTimeStep no;\n")
    props = cfd / "constant" / "couplingProperties"
    props.write_text(props.read_text().replace("DRAG_MODEL", v["drag"]))
    toml = (run_dir / "coupled.toml").read_text()
    toml = re.sub(r"timestep = .*", f"timestep = {v['dem_dt']!r}", toml)
    toml = re.sub(r"interval = .*", f"interval = {v['interval']}", toml)
    toml = toml.replace("[dem]\n", "[dem]\nvariables = { d = %r, rho = %r, height = %r, width = %r, np = %r }\n"
                        % (v["d"], v["rho"], h, w, v["np"]))
    (run_dir / "coupled.toml").write_text(toml)
    rng = np.random.default_rng(seed)
    xy = (0.25 + 0.5 * rng.random((v["n"], 2))) * w if v["n"] > 1 else np.full((1, 2), 0.5 * w)
    z = (0.7 + 0.2 * rng.random(v["n"])) * h if v["n"] > 1 else np.full(1, v.get("release", 0.8) * h)
    (run_dir / "dem" / "parcels.in").write_text(
        "".join(f"create_atoms 1 single {x!r} {y!r} {zz!r} units box\n" for (x, y), zz in zip(xy.tolist(), z.tolist())))


CASE = CaseInfo(
    name="settling",
    summary="single parcels and a dilute cloud reach the drag law's terminal velocity (coupled, ~1 min)",
    variants=tuple(VARIANTS), default=tuple(VARIANTS), one_variant=False,
    required=("coupled.toml", "dem/in.dem", "cfd/0/U", "cfd/constant/couplingProperties", "cfd/system/fvSchemes"))


def run(case_dir: Path, *, quick: bool = False, variants: list[str] | None = None, quiet: bool = False,
        dem_ranks: int | None = None, cfd_ranks: int | None = None, restart: bool = False,
        analyse_only: bool = False, write_results: bool = False, command: str | None = None) -> dict[str, Any]:
    """Run the variants; write ``results.json`` and ``settling.png`` (into ``output/results``, or
    ``results/`` with ``write_results``).

    The case is small already: ``quick`` runs the same.

    Parameters
    ----------
    case_dir
        The case folder (templates; the runs go to ``output/<variant>``).
    variants
        Names of `VARIANTS` (default: all).
    quiet
        No progress lines.
    dem_ranks, cfd_ranks
        MPI ranks of each code (default: coupled.toml's).
    restart
        Continue the runs in ``output/`` from their latest checkpoints.
    analyse_only
        Analyse the runs in ``output/`` again.
    write_results
        Write into ``results/`` (the committed results).
    command
        The command recorded in the JSON.
    """
    names = list(variants or VARIANTS)
    out, res_dir = case_dir / "output", results_dir(case_dir, write_results)
    if restart or analyse_only:
        for name in names:
            require_run(out / name, "--restart" if restart else "--analyse-only")
    out.mkdir(exist_ok=True)
    res_dir.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {"case": "settling", **provenance(command or "bgkcfd run-case cases/settling"),
                               "rho_f": RHO_F, "mu": MU, "variants": {}}
    for name in names:
        v = VARIANTS[name]
        run_dir = out / name
        if not analyse_only:
            if not restart:
                _write_variant(case_dir, run_dir, v, seed=15485863 + list(VARIANTS).index(name))
            run_coupled(run_dir, dem_ranks=dem_ranks, cfd_ranks=cfd_ranks, restart=restart,
                        progress=None if quiet else sys.stderr)
        results["variants"][name] = analyse(run_dir, name)
    (res_dir / "results.json").write_text(json.dumps(results, indent=1))
    plot(results, res_dir / "settling.png")
    if write_results and res_dir.resolve() == results_dir(CASE_DIR, True).resolve():
        render_readme(results, README)
    return results


def block_results(results: dict[str, Any]) -> str:
    """``settling-results``: each variant's slip at the end against its drag law, then the provenance."""
    label = {"WenYu": "Wen–Yu", "DiFelice": "Di Felice", "Gidaspow": "Gidaspow"}
    rows = [[f"`{name}`", label.get(v["drag"], v["drag"]), f"{v['n']} × {v['np']:g}", f"{v['d'] * 1e6:g}",
             _g(v["reynolds"], 2), _e(v["slip_reference_mean"], 4), _e(v["slip_mean"], 4),
             _e(v["max_abs_relative_error"])]
            for name, v in results["variants"].items()]
    lines = _table(["variant", "drag law", "parcels × N_p", "d [µm]", "Re", "terminal slip of the law [m/s]",
                    "mean slip at the end [m/s]", "largest relative error"], rows)
    stokes = results["variants"].get("stokes")
    if stokes:
        lines += ["", f"`stokes` against Stokes' law ({_e(stokes['stokes_velocity'], 4)} m/s): "
                  f"{_pct(stokes['stokes_relative_error'], 3)}, Wen–Yu's correction 0.15 Re^0.687 = "
                  f"{_e(0.15 * stokes['reynolds'] ** 0.687)} at this Re."]
    lines += ["", f"Results file `results/results.json`: commit {_commit(results)}, tree {_tree(results)}, "
              f"command {_command(results)}, machine {_machine(results)}, load average {_load(results)}."]
    return "\n".join(lines)


def render_readme(results: dict[str, Any], readme: Path) -> None:
    """Write the results block of the case README (``<!-- begin settling-results -->`` ... ``end``)."""
    write_blocks(readme, {"settling-results": block_results(results)}, "settling-")


def run_case(case_dir: Path, opts: RunOptions) -> dict[str, Any]:
    """`run` with the options of ``bgkcfd run-case``."""
    return run(case_dir, quick=opts.quick, variants=list(opts.variants) or None, quiet=opts.quiet,
               dem_ranks=opts.dem_ranks, cfd_ranks=opts.cfd_ranks, restart=opts.restart,
               analyse_only=opts.analyse_only, write_results=opts.write_results, command=opts.command)


def analyse(run_dir: Path, name: str) -> dict[str, Any]:
    """Slip against the drag law's terminal slip at each parcel's gas fraction, of the run of variant ``name``."""
    v = VARIANTS[name]
    _, snap = read_dump(run_dir / "dem" / "final.txt")[-1]
    if len(snap["id"]) != v["n"]:
        raise RuntimeError(f"settling {name}: {len(snap['id'])} of {v['n']} parcels left in the DEM box")
    th = read_thermo(run_dir / "dem" / "log.liggghts")[-1]
    vz, ufz = snap["vz"], snap["f_cfd[4]"]
    slip = ufz - vz  # > 0: the parcel falls through the gas
    # gas fraction of each parcel's cell, from the parcels in it
    vp = math.pi / 6 * v["d"] ** 3
    cells, counts = np.unique(snap["f_cfd[8]"], return_counts=True)
    theta = dict(zip(cells, counts * v["np"] * vp / snap["f_cfd[9]"][0]))
    alpha = np.array([1.0 - theta[c] for c in snap["f_cfd[8]"]])
    ref = np.array([terminal_slip(v["drag"], a, v["d"], v["rho"]) for a in alpha])
    err = slip / ref - 1.0
    entry: dict[str, Any] = {**{k2: (list(v2) if isinstance(v2, tuple) else v2) for k2, v2 in v.items()},
                             "slip_mean": float(slip.mean()), "slip_reference_mean": float(ref.mean()),
                             "max_abs_relative_error": float(np.abs(err).max()),
                             "reynolds": float(RHO_F * ref.mean() * v["d"] / MU),
                             "time": th["Time"].tolist(), "mean_vz": th["vz"].tolist()}
    if name == "stokes":
        stokes = (v["rho"] - RHO_F) * G * v["d"] ** 2 / (18 * MU)
        entry["stokes_velocity"] = stokes
        entry["stokes_relative_error"] = float(slip.mean() / stokes - 1.0)
    return entry


def main(argv: list[str] | None = None) -> int:
    """``python -m bgkcfd.cases.settling CASE_DIR [options]`` (``--help``)."""
    from ..cli import case_main

    return case_main(CASE.name, argv)


def plot(results: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results["variants"])
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.6), squeeze=False)
    for ax, name in zip(axes[0], names):
        v = results["variants"][name]
        ax.plot(v["time"], -np.array(v["mean_vz"]), label="parcels (mean)")
        ax.axhline(v["slip_reference_mean"], color="k", ls=":", label=f"{v['drag']} terminal slip")
        ax.set(xlabel="t [s]", ylabel="settling velocity [m/s]",
               title=f"{name}: d = {v['d'] * 1e6:.0f} um, Re = {v['reynolds']:.2g}\n"
                     f"error {v['max_abs_relative_error'] * 100:.3f} %")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
