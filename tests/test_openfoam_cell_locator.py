"""bgkParcelFoam's cellLocator (openfoam-solver/lib/voidFractionModels/cellLocator.H) against
polyMesh::findCell, through the test application openfoam-solver/tests/cellLocatorCheck:
random points in and around two blockMesh meshes (the channel's paper grid, and a graded,
sheared block), each located from a random seed, from the previous point's cell and without
a seed. Every point must land in findCell's cell (-1 outside); points within 1e-9 of a face
plane of either answer are not compared (two cells hold them). Then the sub-points of smoothing
kernels (findOffsets, planes evaluated once per kernel) against find() point by point."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from bgkcfd import run_openfoam

pytestmark = pytest.mark.openfoam

CONTROL = """FoamFile { version 2.0; format ascii; class dictionary; object controlDict; }
application cellLocatorCheck; startFrom startTime; startTime 0; stopAt endTime; endTime 1; deltaT 1;
writeControl timeStep; writeInterval 1;
"""
SCHEMES = "FoamFile { version 2.0; format ascii; class dictionary; object %s; }\n"

MESHES = {
    # the channel's paper grid: 40 x 15 x 9 uniform cells in 0.6 x 0.15 x 0.09 m
    "channel": ("(0 0 0) (0.6 0 0) (0.6 0.15 0) (0 0.15 0) (0 0 0.09) (0.6 0 0.09) (0.6 0.15 0.09) (0 0.15 0.09)",
                "(40 15 9) simpleGrading (1 1 1)"),
    # a sheared block (parallelepiped: planar faces, no right angles), graded in every direction
    "sheared": ("(0 0 0) (1 0 0) (1.4 1 0) (0.4 1 0) (0.2 0.1 1) (1.2 0.1 1) (1.6 1.1 1) (0.6 1.1 1)",
                "(30 20 12) simpleGrading (4 0.25 2)"),
}


def make_mesh(case: Path, vertices: str, blocks: str) -> None:
    (case / "system").mkdir(parents=True)
    (case / "system" / "controlDict").write_text(CONTROL)
    for name in ("fvSchemes", "fvSolution"):
        (case / "system" / name).write_text(SCHEMES % name)
    (case / "system" / "blockMeshDict").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object blockMeshDict; }\n"
        f"vertices ({vertices});\nblocks (hex (0 1 2 3 4 5 6 7) {blocks});\n"
        "boundary ( walls { type wall; faces ((0 4 7 3) (1 2 6 5) (0 1 5 4) (3 7 6 2) (0 3 2 1) (4 5 6 7)); } );\n")
    run_openfoam("blockMesh", case)


@pytest.mark.parametrize("mesh", sorted(MESHES))
def test_locator_finds_the_cell_find_cell_finds(tmp_path, mesh) -> None:
    case = tmp_path / mesh
    make_mesh(case, *MESHES[mesh])
    log = run_openfoam("cellLocatorCheck -points 20000 -seed 7", case)
    line = re.search(r"checked (\d+) points: (\d+) mismatches, (\d+) on a face, (\d+) outside",
                     log.read_text())
    assert line, log.read_text()[-2000:]
    checked, mismatches, on_face, outside = map(int, line.groups())
    assert checked == 20000 and mismatches == 0
    # the grown box puts about 1 - 1/1.2^3 = 42 % of the points outside the mesh
    # (more for the sheared block, whose box is larger than the block)
    assert 0.3 * checked < outside < 0.8 * checked
    assert on_face < 0.001 * 3 * checked
    # the kernel sub-points (cellLocator::findOffsets) against find() from the kernel's centre cell
    line = re.search(r"checked (\d+) offsets: (\d+) mismatches, (\d+) on a face, (\d+) in another cell",
                     log.read_text())
    assert line, log.read_text()[-2000:]
    offsets, mismatches, on_face, other = map(int, line.groups())
    assert offsets > 20000 and mismatches == 0 and on_face < 0.001 * offsets
    # kernels up to three cells wide: most sub-points leave the centre cell, so the walk is tested
    assert other > 0.5 * offsets
