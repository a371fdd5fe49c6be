/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::cellLocator

Description
    Finds the cell containing a point: first the seed cell (the previous
    cell of the parcel, when known), then its face neighbours and the cells
    sharing a point with it (face-plane tests), then the mesh's octree
    search (polyMesh::findCell, tet decomposition).  Returns -1 outside the
    mesh.

\*---------------------------------------------------------------------------*/

#ifndef bgkCellLocator_H
#define bgkCellLocator_H

#include "polyMesh.H"

namespace Foam
{

class cellLocator
{
    const polyMesh& mesh_;

public:

    explicit cellLocator(const polyMesh& mesh) : mesh_(mesh) {}

    label find(const point& p, const label seed = -1) const
    {
        if (seed >= 0 && seed < mesh_.nCells())
        {
            // Cheap face-plane tests (exact for convex cells) on the seed,
            // its face neighbours, then the cells sharing a point with it
            if (inCell(p, seed))
            {
                return seed;
            }
            for (const label nbr : mesh_.cellCells()[seed])
            {
                if (inCell(p, nbr))
                {
                    return nbr;
                }
            }
            for (const label pti : mesh_.cellPoints()[seed])
            {
                for (const label c : mesh_.pointCells()[pti])
                {
                    if (c != seed && inCell(p, c))
                    {
                        return c;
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
};

} // End namespace Foam

#endif
