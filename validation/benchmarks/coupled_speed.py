"""Wall time per simulated second of two coupled scenes, for builds and coupling modes side by side.

    python validation/benchmarks/coupled_speed.py [--scenes bed channel] [--lags 0 1]
        [--kernels divided boxOverlap] [--before CHECKOUT CACHE] [--quick] [--write-results | --out PREFIX]

Scenes (short spans of the real cases, run by the case drivers' own writers):

* ``bed``: cases/fluidized-bed, coarse variant (10 x 10 x 32 cells, 20 400
  parcels, HarrisCrighton packing, one liquid species),
  fluidized at the L3 gas velocity from the warm start; measured from 0.2 to
  1.0 s;
* ``channel``: cases/channel-injection Case 1 on the paper grid (40 x 15 x 9),
  the feed and the liquid jet, the jet started at 0.1 s (the case: 0.5 s, when
  the feed has filled the duct; here it has filled a third of it, which keeps
  the runs short; the case's schedule needs whole checkpoints of 0.1 s);
  measured from 0.2 to 0.4 s.

The rate is the OpenFOAM log's ClockTime between the two times over their
difference (start-up and mesh generation excluded). ``--kernels`` names the
volume-fraction kernels to run this build with (the cases' default is
``divided``; ``boxOverlap`` is the exact cube overlap). ``--before CHECKOUT
CACHE`` runs the same scenes with another checkout of this project and its
build cache (``BGK_CFDEM_CACHE``), e.g. the commit before a change, lock step
only (older builds have no lag), back to back with this one. Run it on an
otherwise idle machine: the JSON records the load average before and after.
Writes coupled_speed.json and coupled_speed.png into output/ next to this
script (ignored by git), or PREFIX.json and PREFIX.png with --out; with
--write-results it replaces the committed ones next to this script and
renders them into the block coupled-speed of validation/speed-accuracy.md.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from bgkcfd import provenance, replace_block
from bgkcfd.benchmarks._outputs import add_output_options, given_arguments, results_of

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
REPORT = HERE.parent / "speed-accuracy.md"

# (from, to) simulated seconds of the measured span per scene
# (the clock counts whole seconds: spans of 20-100 s of wall time keep each rate within a few per cent)
SPANS = {"bed": (0.2, 1.0), "channel": (0.2, 0.4)}
QUICK_SPANS = {"bed": (0.1, 0.2), "channel": (0.1, 0.2)}  # --quick: the scripts' path in a minute, no usable rate

# Runs inside the checkout under test (its own bgkcfd), so that an older build runs its own drivers.
DRIVER = r'''
import dataclasses, json, re, sys
from pathlib import Path
from bgkcfd import run_coupled
scene, root, run_dir, lag, end = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
kernel = sys.argv[6]
# the kernel is set only when it is not the default, so that builds older than boxOverlap run too
other_kernel = {} if kernel == "divided" else {"kernel": kernel}
if scene == "bed":
    from bgkcfd.cases import fluidized_bed as fb
    v = dict(fb.VARIANTS["coarse"], startup=end, checkpoint=end, **other_kernel)
    fb._write_variant(root / "cases" / "fluidized-bed", run_dir, v, fb.U_L3, seed=15485863)
else:
    from bgkcfd.cases import channel_injection as ch
    grid = dataclasses.replace(ch.GRIDS["paper"], end=end, average_from=0.5 * end, jet_start=0.1, **other_kernel)
    ch.write_run(root / "cases" / "channel-injection", run_dir, ch.CASES[1], grid)
if lag:
    toml = run_dir / "coupled.toml"
    text = toml.read_text()
    assert "[coupling]\n" in text, toml
    # the drivers that write a lag (lag = 0) get it replaced; older ones get it added to [coupling]
    text, n = re.subn(r"(?m)^lag = \d+$", "lag = %d" % lag, text)
    if n == 0:
        text = text.replace("[coupling]\n", "[coupling]\nlag = %d\n" % lag, 1)
    toml.write_text(text)
run_coupled(run_dir, progress=None)
'''


def clock_rate(log: Path, t0: float, t1: float) -> float:
    """ClockTime between simulated times t0 and t1 of an OpenFOAM log, per simulated second."""
    text = log.read_text(errors="replace")
    times = [float(t) for t in re.findall(r"^Time = (\S+)$", text, re.M)]
    clocks = [float(c) for c in re.findall(r"ClockTime = (\S+) s", text)]
    pairs = list(zip(times, clocks))
    if not pairs:
        raise RuntimeError(f"{log}: no time steps")

    def clock_at(t: float) -> float:
        for time, clock in pairs:
            if time >= t - 1e-9:
                return clock
        raise RuntimeError(f"{log}: the run ends at {pairs[-1][0]} s, before {t} s")

    return (clock_at(t1) - clock_at(t0)) / (t1 - t0)


def run_scene(checkout: Path, cache: Path | None, scene: str, lag: int, tmp: Path, kernel: str = "divided",
              spans: dict[str, tuple[float, float]] = SPANS) -> float:
    """Run one scene with one checkout's code and build; wall seconds per simulated second."""
    run_dir = tmp / f"{scene}-{checkout.name}-lag{lag}-{kernel}"
    env = dict(os.environ)
    if cache is not None:
        env["BGK_CFDEM_CACHE"] = str(cache)
    t0, t1 = spans[scene]
    python = checkout / ".venv" / "bin" / "python"
    subprocess.run([str(python), "-c", DRIVER, scene, str(checkout), str(run_dir), str(lag), repr(t1), kernel],
                   check=True, env=env, cwd=checkout)
    return clock_rate(run_dir / "cfd" / "log.bgkParcelFoam", t0, t1)


def plot(results: dict[str, Any], path: Path) -> None:
    """Bars: wall seconds per simulated second per scene and run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(results["scenes"])
    fig, axes = plt.subplots(1, len(scenes), figsize=(5 * len(scenes), 4), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        runs = results["scenes"][scene]["runs"]
        labels = list(runs)
        ax.bar(labels, [runs[k] for k in labels], color=[f"C{i}" for i in range(len(labels))])
        for i, k in enumerate(labels):
            ax.annotate(f"{runs[k]:.0f}", (i, runs[k]), ha="center", va="bottom", fontsize=8)
        ax.set(ylabel="wall seconds per simulated second", title=f"{scene}: {results['scenes'][scene]['what']}")
        ax.tick_params(axis="x", labelsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"coupled runs, 1 DEM + 1 CFD rank; load average before {results['load_average']}, "
                 f"after {results['load_average_after']}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render(results: dict[str, Any], report: Path = REPORT) -> None:
    """The table of ``results`` in the block ``coupled-speed`` of ``report``."""
    labels: list[str] = []
    for entry in results["scenes"].values():
        labels += [k for k in entry["runs"] if k not in labels]
    rows = ["| scene | span [s] | " + " | ".join(f"{k} [s/s]" for k in labels) + " | speed-up |",
            "|---|---|" + "---|" * len(labels) + "---|"]
    for scene, entry in results["scenes"].items():
        cells = [f"{entry['runs'][k]:.0f}" if k in entry["runs"] else "" for k in labels]
        speed = ", ".join(f"{k}: {v:.2f}x" for k, v in entry.get("speedup", {}).items() if v != 1.0)
        rows.append(f"| {entry['what']} | {entry['span'][0]:g}-{entry['span'][1]:g} | " + " | ".join(cells)
                    + f" | {speed} |")
    rows.append("")
    # ClockTime counts whole seconds: a rate's resolution is 1 s over the span's clock time
    shares = [1.0 / (rate * (e["span"][1] - e["span"][0]))
              for e in results["scenes"].values() for rate in e["runs"].values()]
    commit = results.get("before_commit")
    before = f" (CHECKOUT: commit {commit[:10]}, CACHE its build)" if commit else ""
    rows.append(f"Load average before {results['load_average']}, after {results['load_average_after']}; "
                f"commit {results['commit'][:10]}{' (modified tree)' if results.get('dirty') else ''}; "
                f"`{results['command']}`{before}. ClockTime counts whole seconds: each rate is good to 1 s over the "
                f"span ({100 * min(shares):.0f}-{100 * max(shares):.0f} % here).")
    replace_block(report, "coupled-speed", "\n".join(rows))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="+", choices=sorted(SPANS), default=None,
                   help="default: bed and channel (--quick: bed)")
    p.add_argument("--quick", action="store_true",
                   help=f"spans {QUICK_SPANS['bed'][0]:g}-{QUICK_SPANS['bed'][1]:g} s: a check that the scenes run, "
                        "not a measurement (not with --write-results)")
    p.add_argument("--lags", nargs="+", type=int, choices=(0, 1), default=[0, 1])
    p.add_argument("--kernels", nargs="+", choices=("divided", "boxOverlap"), default=["divided"],
                   help="bgkParcelFoam volume-fraction kernels of this build's runs (default divided, the cases' "
                        "default; the --before build runs divided)")
    p.add_argument("--before", nargs=2, metavar=("CHECKOUT", "CACHE"), default=None)
    p.add_argument("--before-label", default="before", help="name of the --before build in the results")
    add_output_options(p, "coupled_speed", out="prefix of the JSON and PNG files",
                       renders="the block coupled-speed of validation/speed-accuracy.md")
    a = p.parse_args()
    if a.quick and a.write_results:
        p.error("--quick with --write-results: the committed results are those of the full spans")
    spans = QUICK_SPANS if a.quick else SPANS
    a.scenes = a.scenes or (["bed"] if a.quick else ["bed", "channel"])
    target = results_of(a, "coupled_speed")
    words = given_arguments(sys.argv[1:])
    before_commit = None
    if a.before:
        # the --before build is recorded by its commit, not by where it sits on this machine
        before_commit = subprocess.run(["git", "-C", a.before[0], "rev-parse", "HEAD"], check=True,
                                       capture_output=True, text=True).stdout.strip()
        at = words.index(next(w for w in words if "--before".startswith(w.split("=", 1)[0]) and len(w) > 2))
        words[at:at + 3] = ["--before", "CHECKOUT", "CACHE"]
    command = target.command("coupled_speed", words)
    results: dict[str, Any] = {**provenance(command), "spans": spans, "before_commit": before_commit, "scenes": {}}
    what = {"bed": "fluidized bed, coarse, L3 gas velocity", "channel": "channel Case 1, paper grid"}
    with tempfile.TemporaryDirectory(prefix="coupled-speed-") as tmp_name:
        tmp = Path(tmp_name)
        for scene in a.scenes:
            runs: dict[str, float] = {}
            if a.before:
                runs[f"{a.before_label}, lock step"] = run_scene(Path(a.before[0]).resolve(), Path(a.before[1]),
                                                                 scene, 0, tmp, spans=spans)
            for kernel in a.kernels:
                for lag in a.lags:
                    label = ("lock step" if lag == 0 else "lag 1") + ("" if kernel == "divided" else f", {kernel}")
                    runs[label] = run_scene(ROOT, None, scene, lag, tmp, kernel, spans)
            entry: dict[str, Any] = {"what": what[scene], "span": spans[scene], "runs": runs}
            if a.before:
                base = runs[f"{a.before_label}, lock step"]
                entry["speedup"] = {k: base / v for k, v in runs.items()}
            results["scenes"][scene] = entry
            print(scene, json.dumps(entry), flush=True)
    results["load_average_after"] = provenance(command)["load_average"]
    target.file(".json").write_text(json.dumps(results, indent=1) + "\n")
    plot(results, target.file(".png"))
    if target.committed:
        render(results)
    print(json.dumps(results["scenes"], indent=1))


if __name__ == "__main__":
    main()
