/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::cellLocator

Description
    Finds the cell containing a point: a point outside the bounding box of
    this processor's mesh points is outside its mesh; otherwise first the
    seed cell (the previous cell of the parcel, when known), then its face
    neighbours and the cells sharing a point with it, each tested once
    (face-plane tests), then the mesh's octree search (polyMesh::findCell,
    tet decomposition).  Returns -1 outside the mesh.

    The box test and the single test per neighbour return what the plain
    search returns (no cell lies outside the box of its points; the first
    neighbour containing the point is the same), at a fraction of the cost
    for the sub-points of a smoothing kernel near walls.

\*---------------------------------------------------------------------------*/

#ifndef bgkCellLocator_H
#define bgkCellLocator_H

#include "polyMesh.H"
#include "boundBox.H"
#include "FixedList.H"

namespace Foam
{

class cellLocator
{
    const polyMesh& mesh_;

    //- Bounding box of this processor's points (not the global one)
    const boundBox bounds_;

    //- Neighbours remembered per search so each is tested once; a cell
    //  with more point neighbours than this tests the rest again (correct)
    static constexpr label maxTested = 64;

public:

    explicit cellLocator(const polyMesh& mesh)
    :
        mesh_(mesh),
        bounds_(mesh.points(), false)
    {}

    label find(const point& p, const label seed = -1) const
    {
        if (!bounds_.contains(p))
        {
            return -1;
        }
        if (seed >= 0 && seed < mesh_.nCells())
        {
            // Cheap face-plane tests (exact for convex cells) on the seed,
            // its face neighbours, then the cells sharing a point with it
            if (inCell(p, seed))
            {
                return seed;
            }
            FixedList<label, maxTested> tested;
            label nTested = 0;
            for (const label nbr : mesh_.cellCells()[seed])
            {
                if (inCell(p, nbr))
                {
                    return nbr;
                }
                if (nTested < maxTested)
                {
                    tested[nTested++] = nbr;
                }
            }
            for (const label pti : mesh_.cellPoints()[seed])
            {
                for (const label c : mesh_.pointCells()[pti])
                {
                    if (c == seed || isTested(c, tested, nTested))
                    {
                        continue;
                    }
                    if (inCell(p, c))
                    {
                        return c;
                    }
                    if (nTested < maxTested)
                    {
                        tested[nTested++] = c;
                    }
                }
            }
        }
        // Octree search with tet decomposition (robust, slower)
        return mesh_.findCell(p);
    }

    //- Face-plane point-in-cell test
    bool inCell(const point& p, const label celli) const
    {
        return mesh_.pointInCell(p, celli, polyMesh::FACE_PLANES);
    }

private:

    static bool isTested
    (
        const label c,
        const FixedList<label, maxTested>& tested,
        const label nTested
    )
    {
        for (label i = 0; i < nTested; ++i)
        {
            if (tested[i] == c)
            {
                return true;
            }
        }
        return false;
    }
};

} // End namespace Foam

#endif
