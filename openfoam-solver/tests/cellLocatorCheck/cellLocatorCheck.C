/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Application
    cellLocatorCheck

Description
    Test of Foam::cellLocator (libbgkParcelCoupling) against the mesh's own
    search: random points in and around the mesh's bounding box, each
    located from a random seed cell, from the cell of the previous point
    (a walk of a few cells) and without a seed, must give the cell that
    polyMesh::findCell (octree, tet decomposition) gives, -1 outside.

    A point within "tolerance" (relative to the box) of a face plane of
    the cell either search found is counted as "on a face" and not
    compared: there two cells hold it and either answer is right.  Then
    cellLocator::findOffsets (the sub-points of a smoothing kernel) against
    find() on the same kind of points, and cellLocator::countOffsets
    against the cells of findOffsets counted in the order first met.

Usage
    cellLocatorCheck [-points N] [-seed S] [-tolerance T]

    Prints "checked N points: M mismatches, F on a face, O outside",
    "checked N offsets: M mismatches, F on a face, C in another cell" and
    "checked countOffsets: M mismatches"; a FatalError when M > 0.

\*---------------------------------------------------------------------------*/

#include "argList.H"
#include "Time.H"
#include "polyMesh.H"
#include "Random.H"
#include "cellLocator.H"

using namespace Foam;

namespace
{

// Distance of p to the nearest face plane of cell c (over the box size)
scalar nearestFacePlane(const polyMesh& mesh, const point& p, const label c)
{
    scalar d = GREAT;
    for (const label f : mesh.cells()[c])
    {
        const vector& S = mesh.faceAreas()[f];
        d = min(d, mag((p - mesh.faceCentres()[f]) & S)/mag(S));
    }
    return d;
}

} // End anonymous namespace


int main(int argc, char *argv[])
{
    argList::addNote("Checks bgk-cfdem's cellLocator against polyMesh::findCell");
    argList::noParallel();
    argList::addOption("points", "N", "random points (default 20000)");
    argList::addOption("seed", "S", "random seed (default 1)");
    argList::addOption("tolerance", "T", "face-plane tolerance / box size (default 1e-9)");

    #include "setRootCase.H"
    #include "createTime.H"
    #include "createPolyMesh.H"

    const label nPoints = args.getOrDefault<label>("points", 20000);
    const label seed = args.getOrDefault<label>("seed", 1);
    const scalar tol = args.getOrDefault<scalar>("tolerance", 1e-9);
    if (nPoints < 1)
    {
        FatalErrorInFunction
            << "-points " << nPoints << ": expected a positive count"
            << exit(FatalError);
    }

    const cellLocator locator(mesh);
    const boundBox& bb = mesh.bounds();
    const vector span = bb.span();
    const scalar scale = mag(span);
    Random rnd(seed);

    label mismatches = 0, onFace = 0, outside = 0, previous = -1;
    for (label i = 0; i < nPoints; ++i)
    {
        // the box grown by 10 % on every side: some points are outside
        const point p = bb.min() - 0.1*span + cmptMultiply(1.2*span, rnd.sample01<vector>());
        const label expected = mesh.findCell(p);
        const label seeds[3] = {rnd.position<label>(0, mesh.nCells() - 1), previous, -1};
        if (expected < 0)
        {
            ++outside;
        }
        for (const label s : seeds)
        {
            const label found = locator.find(p, s);
            if (found == expected)
            {
                continue;
            }
            const bool nearFace =
                (found >= 0 && nearestFacePlane(mesh, p, found) < tol*scale)
             || (expected >= 0 && nearestFacePlane(mesh, p, expected) < tol*scale);
            if (nearFace)
            {
                ++onFace;
                continue;
            }
            if (++mismatches <= 10)
            {
                Info<< "mismatch: point " << p << " seed " << s << ": found "
                    << found << ", findCell " << expected << nl;
            }
        }
        previous = expected;
    }

    Info<< "checked " << nPoints << " points: " << mismatches
        << " mismatches, " << onFace << " on a face, " << outside
        << " outside" << endl;
    if (mismatches)
    {
        FatalErrorInFunction
            << mismatches << " of " << nPoints
            << " points not in the cell polyMesh::findCell gives"
            << exit(FatalError);
    }

    // findOffsets (the sub-points of a smoothing kernel) against find():
    // kernels of radius up to about three cells around random points in
    // the mesh, with the sub-cube centres of a 5 x 5 x 5 division of the
    // unit ball
    DynamicList<vector> unit;
    for (label i = 0; i < 5; ++i)
    {
        for (label j = 0; j < 5; ++j)
        {
            for (label k = 0; k < 5; ++k)
            {
                const vector u(-0.8 + 0.4*i, -0.8 + 0.4*j, -0.8 + 0.4*k);
                if (magSqr(u) <= 1)
                {
                    unit.append(u);
                }
            }
        }
    }
    scalar uMax = 0;
    for (const vector& u : unit)
    {
        uMax = max(uMax, mag(u));
    }
    const scalar cellSize = Foam::cbrt(bb.volume()/mesh.nCells());
    label nOffsets = 0, offMismatches = 0, offOnFace = 0, otherCell = 0;
    label countMismatches = 0;
    List<label> cells, counted;
    DynamicList<label> kernelCells, kernelCounts, expectCells, expectCounts;
    for (label i = 0; i < nPoints/10; ++i)
    {
        const point x = bb.min() + cmptMultiply(span, rnd.sample01<vector>());
        const label c = mesh.findCell(x);
        if (c < 0)
        {
            continue;
        }
        const scalar R = 3*cellSize*rnd.sample01<scalar>();
        locator.findOffsets(x, R, unit, uMax, c, cells);

        // countOffsets: the cells of findOffsets without the -1s, once each
        // in the order first met, with the number of points in each
        expectCells.clear();
        expectCounts.clear();
        label expectIn = 0;
        for (const label ci : cells)
        {
            if (ci >= 0)
            {
                ++expectIn;
                const label j = expectCells.find(ci);
                if (j < 0)
                {
                    expectCells.append(ci);
                    expectCounts.append(1);
                }
                else
                {
                    ++expectCounts[j];
                }
            }
        }
        const label nIn = locator.countOffsets
        (
            x, R, unit, uMax, c, counted, kernelCells, kernelCounts
        );
        if
        (
            nIn != expectIn || counted != cells
         || kernelCells != expectCells || kernelCounts != expectCounts
        )
        {
            if (++countMismatches <= 10)
            {
                Info<< "mismatch: countOffsets of " << x << " R " << R
                    << ": " << kernelCells << ' ' << kernelCounts
                    << ", findOffsets " << expectCells << ' ' << expectCounts
                    << nl;
            }
        }
        forAll(unit, k)
        {
            ++nOffsets;
            const point p = x + R*unit[k];
            const label expected = locator.find(p, c);
            if (cells[k] >= 0 && cells[k] != c)
            {
                ++otherCell;
            }
            if (cells[k] == expected)
            {
                continue;
            }
            if
            (
                (cells[k] >= 0 && nearestFacePlane(mesh, p, cells[k]) < tol*scale)
             || (expected >= 0 && nearestFacePlane(mesh, p, expected) < tol*scale)
            )
            {
                ++offOnFace;
                continue;
            }
            if (++offMismatches <= 10)
            {
                Info<< "mismatch: offset point " << p << " of " << x
                    << ": findOffsets " << cells[k] << ", find " << expected
                    << nl;
            }
        }
    }
    Info<< "checked " << nOffsets << " offsets: " << offMismatches
        << " mismatches, " << offOnFace << " on a face, " << otherCell
        << " in another cell" << nl
        << "checked countOffsets: " << countMismatches << " mismatches"
        << endl;
    if (offMismatches)
    {
        FatalErrorInFunction
            << offMismatches << " of " << nOffsets
            << " offset points not in the cell find() gives"
            << exit(FatalError);
    }
    if (countMismatches)
    {
        FatalErrorInFunction
            << countMismatches << " kernels counted by countOffsets other"
            << " than their findOffsets cells" << exit(FatalError);
    }

    Info<< "End" << endl;
    return 0;
}
