/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::cellLocator

Description
    Finds the cell containing a point: first the seed cell (the previous
    cell of the parcel, when known), then its face neighbours, then the
    mesh's octree search (polyMesh::findCell).  Returns -1 outside the mesh.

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
            if (mesh_.pointInCell(p, seed))
            {
                return seed;
            }
            for (const label nbr : mesh_.cellCells()[seed])
            {
                if (mesh_.pointInCell(p, nbr))
                {
                    return nbr;
                }
            }
        }
        return mesh_.findCell(p);
    }
};

} // End namespace Foam

#endif
