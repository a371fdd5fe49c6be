/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::cellLocator

Description
    Finds the cell containing a point: a point outside the bounding box of
    this processor's mesh points is outside its mesh; otherwise a walk from
    the seed cell (the previous cell of the parcel, when known) across the
    face whose plane the point is farthest outside of, until a cell holds it
    by the face-plane test; a walk that reaches a boundary face or takes more
    than maxWalk steps falls back to the mesh's octree search
    (polyMesh::findCell, tet decomposition).  Returns -1 outside the mesh.

    The cell found is one that polyMesh::pointInCell (FACE_PLANES, exact for
    convex cells) accepts, as a search of the seed's neighbours would find;
    only for a point on a face shared by two cells may the two differ.  The
    walk tests a few cells where the neighbour search tested up to 27, which
    matters for the sub-points of a smoothing kernel.

\*---------------------------------------------------------------------------*/

#ifndef bgkCellLocator_H
#define bgkCellLocator_H

#include "polyMesh.H"
#include "boundBox.H"
#include "DynamicList.H"

namespace Foam
{

class cellLocator
{
    const polyMesh& mesh_;

    //- Bounding box of this processor's points (not the global one)
    const boundBox bounds_;

    //- Face area magnitudes (v1912's primitiveMesh does not keep them)
    const scalarField magSf_;

    //- Longest walk before the octree search takes over
    static constexpr label maxWalk = 16;

    //- Work space of findOffsets (cells visited and their face planes;
    //  kept between calls, so nothing is allocated per parcel)
    mutable DynamicList<label> visited_;
    mutable DynamicList<label> planeStart_;
    mutable DynamicList<label> planeFace_;
    mutable DynamicList<scalar> planeDistance_;
    mutable DynamicList<vector> planeNormal_;

    //- Walk from cell c toward p; the cell holding p, or -1 if the walk
    //  reached a boundary face or maxWalk steps
    label walk(const point& p, label c) const
    {
        const cellList& cells = mesh_.cells();
        const vectorField& Cf = mesh_.faceCentres();
        const vectorField& Sf = mesh_.faceAreas();
        const labelList& own = mesh_.faceOwner();
        const labelList& nei = mesh_.faceNeighbour();

        for (label step = 0; step < maxWalk; ++step)
        {
            // the face plane p is farthest outside of (outward normal of c);
            // none: c holds p, as pointInCell(FACE_PLANES) decides
            label exitFace = -1;
            scalar exitDistance = 0;
            for (const label f : cells[c])
            {
                scalar d = (p - Cf[f]) & Sf[f];
                if (own[f] != c)
                {
                    d = -d;
                }
                // the distance (a division) only for planes p is outside of:
                // none for the usual point inside its seed cell
                if (d > 0 && (d /= magSf_[f]) > exitDistance)
                {
                    exitDistance = d;
                    exitFace = f;
                }
            }
            if (exitFace < 0)
            {
                return c;
            }
            if (!mesh_.isInternalFace(exitFace))
            {
                return -1;
            }
            c = (own[exitFace] == c) ? nei[exitFace] : own[exitFace];
        }
        return -1;
    }

public:

    explicit cellLocator(const polyMesh& mesh)
    :
        mesh_(mesh),
        bounds_(mesh.points(), false),
        magSf_(mag(mesh.faceAreas()))
    {}

    //- True if the ball of radius R around p lies inside cell c with a
    //  relative margin: every point of it is then found in c by find()
    //  seeded with c (the face-plane test of walk() with round-off room)
    bool holdsBall(const point& p, const scalar R, const label c) const
    {
        const vectorField& Cf = mesh_.faceCentres();
        const vectorField& Sf = mesh_.faceAreas();
        const labelList& own = mesh_.faceOwner();
        const scalar inner = -R*(1 + 1e-6) - SMALL*mag(p);
        for (const label f : mesh_.cells()[c])
        {
            // the distance times |Sf| against the margin times |Sf| (no
            // division; the margin is far above the round-off either way)
            scalar d = (p - Cf[f]) & Sf[f];
            if (own[f] != c)
            {
                d = -d;
            }
            if (d > inner*magSf_[f])
            {
                return false;
            }
        }
        return true;
    }

    //- The cells of the points x + R*u[k] (-1 outside the mesh), as
    //  find(x + R*u[k], seed) decides, but with each face plane of the
    //  cells walked through evaluated once, at x: the signed distance of
    //  x + R*u to a plane is a + R*(u & n).  The same cells as find(),
    //  except for points within round-off of a face.  A plane farther
    //  behind x than R*uMax (uMax >= every |u[k]|, with room for
    //  round-off) has no point outside it and is not tested.  For the
    //  sub-points of a smoothing kernel.
    void findOffsets
    (
        const point& x,
        const scalar R,
        const UList<vector>& u,
        const scalar uMax,
        const label seed,
        List<label>& result
    ) const
    {
        result.setSize(u.size());
        if (seed < 0 || seed >= mesh_.nCells())
        {
            forAll(u, k)
            {
                result[k] = find(x + R*u[k], seed);
            }
            return;
        }
        const cellList& cells = mesh_.cells();
        const vectorField& Cf = mesh_.faceCentres();
        const vectorField& Sf = mesh_.faceAreas();
        const labelList& own = mesh_.faceOwner();
        const labelList& nei = mesh_.faceNeighbour();

        visited_.clear();
        planeStart_.clear();
        planeFace_.clear();
        planeDistance_.clear();
        planeNormal_.clear();

        // planes of cell c at x (outward unit normals), once per call; the
        // distances of the points to a skipped plane are all <= 0
        const scalar behind = -R*uMax*(1 + 1e-6);
        auto planes = [&](const label c) -> label
        {
            const label v = visited_.find(c);
            if (v >= 0)
            {
                return v;
            }
            visited_.append(c);
            planeStart_.append(planeFace_.size());
            for (const label f : cells[c])
            {
                const scalar sign = own[f] == c ? 1 : -1;
                const vector n = (sign/magSf_[f])*Sf[f];
                const scalar a = (x - Cf[f]) & n;
                if (a > behind)
                {
                    planeFace_.append(f);
                    planeDistance_.append(a);
                    planeNormal_.append(n);
                }
            }
            planeStart_.append(planeFace_.size());  // end of this cell
            return visited_.size() - 1;
        };

        // A ball that crosses one face of the seed only, into a neighbour
        // whose other faces it does not reach (a kernel on a face, not at an
        // edge or corner): the walk takes a point across that face exactly
        // when its distance to it is > 0, and stops there (the neighbour's
        // plane is the same with the sign flipped, exactly)
        {
            const label v0 = planes(seed);
            const label j = planeStart_[2*v0];
            if (planeStart_[2*v0 + 1] == j + 1 && mesh_.isInternalFace(planeFace_[j]))
            {
                const label f = planeFace_[j];
                const label nb = own[f] == seed ? nei[f] : own[f];
                const label v1 = planes(nb);
                const label j1 = planeStart_[2*v1];
                if (planeStart_[2*v1 + 1] == j1 + 1 && planeFace_[j1] == f)
                {
                    const scalar a = planeDistance_[j];
                    const vector& n = planeNormal_[j];
                    forAll(u, k)
                    {
                        result[k] = a + R*(u[k] & n) > 0 ? nb : seed;
                    }
                    return;
                }
            }
        }

        forAll(u, k)
        {
            label c = seed;
            label found = -2;   // -2: not decided here, ask find()
            for (label step = 0; step < maxWalk; ++step)
            {
                const label v = planes(c);
                label exitFace = -1;
                scalar exitDistance = 0;
                for (label j = planeStart_[2*v]; j < planeStart_[2*v + 1]; ++j)
                {
                    const scalar d =
                        planeDistance_[j] + R*(u[k] & planeNormal_[j]);
                    if (d > exitDistance)
                    {
                        exitDistance = d;
                        exitFace = planeFace_[j];
                    }
                }
                if (exitFace < 0)
                {
                    found = c;
                    break;
                }
                if (!mesh_.isInternalFace(exitFace))
                {
                    break;
                }
                c = (own[exitFace] == c) ? nei[exitFace] : own[exitFace];
            }
            // walls, outside the mesh, long walks: the exact search
            result[k] = found >= -1 ? found : find(x + R*u[k], seed);
        }
    }

    //- The mesh searched
    const polyMesh& mesh() const
    {
        return mesh_;
    }

    label find(const point& p, const label seed = -1) const
    {
        if (!bounds_.contains(p))
        {
            return -1;
        }
        if (seed >= 0 && seed < mesh_.nCells())
        {
            const label c = walk(p, seed);
            if (c >= 0)
            {
                return c;
            }
        }
        // Octree search with tet decomposition (robust, slower)
        return mesh_.findCell(p);
    }
};

} // End namespace Foam

#endif
