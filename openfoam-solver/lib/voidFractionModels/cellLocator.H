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

    //- Face centres and area vectors, copied like magSf_ (the mesh does
    //  not move): read without an out-of-line call per cell
    const vectorField Cf_;
    const vectorField Sf_;

    //- Unit normals out of the owners, (1/|Sf|)*Sf (zero for a face of
    //  zero area, which has no plane), made once instead of a division
    //  per face and kernel.  A cell's outward normal is one of them times
    //  sign = +1 (owner) or -1 (neighbour): bit for bit (sign/|Sf|)*Sf,
    //  since a quotient and a product change only their sign with the
    //  sign of one operand
    vectorField unitSf_;

    //- The faces of cell c at [cellFaceStart_[c], cellFaceStart_[c+1]) of
    //  cellFaces_, in the order of mesh.cells()[c]: f for a face the cell
    //  owns, ~f (= -1 - f) for one it is the neighbour of (a cell's faces
    //  and their sides read in a row)
    labelList cellFaceStart_;
    labelList cellFaces_;

    //- A face plane of a cell met by findOffsets: outward unit normal n,
    //  signed distance a of the kernel's centre x, the face (signed as in
    //  cellFaces_) and the slot of the cell behind it once a walk has
    //  crossed it
    struct plane
    {
        vector n;
        scalar a;
        label face;
        label next;
    };

    //- plane::next of a face not crossed yet and of a boundary face
    static constexpr label unknownSlot = -1;
    static constexpr label boundarySlot = -2;

    //- Work space of findOffsets, kept between calls so that nothing is
    //  allocated per parcel: the cells met (slots) in order, the planes
    //  of slot s at [planeStart_[s], planeStart_[s+1]), the slot of every
    //  mesh cell (-1: not met; only the cells met are reset after a call)
    //  so that a cell's planes are found with one read, the plane each
    //  sub-point leaves the seed across (-1: none) and the sub-points that
    //  leave it, in order
    mutable DynamicList<label> slotCell_;
    mutable DynamicList<label> planeStart_;
    mutable DynamicList<plane> planes_;
    mutable labelList cellSlot_;
    mutable DynamicList<label> exitPlane_;
    mutable DynamicList<label> leaving_;

    //- Give cell c the next slot, with those planes of its faces at x
    //  that a sub-point can be outside of (a > behind: the distances of
    //  the sub-points to a plane left out are all <= 0)
    label addSlot(const label c, const point& x, const scalar behind) const
    {
        const label s = slotCell_.size();
        slotCell_.append(c);
        cellSlot_[c] = s;

        // Each plane written at the end and kept by counting it: the test
        // goes either way face by face, a branch on it would be mispredicted
        // half of the time.  The distance is (x - Cf) & n written out (the
        // same operations in the same order, without temporaries)
        const label q0 = cellFaceStart_[c];
        const label q1 = cellFaceStart_[c + 1];
        const label n0 = planes_.size();
        planes_.setSize(n0 + q1 - q0);
        plane* pl = planes_.data() + n0;
        const scalar x0 = x.x();
        const scalar x1 = x.y();
        const scalar x2 = x.z();
        for (label q = q0; q < q1; ++q)
        {
            const label g = cellFaces_[q];
            const label f = g >= 0 ? g : ~g;
            const scalar sign = g >= 0 ? 1 : -1;
            const vector& S = unitSf_[f];
            const vector& C = Cf_[f];
            const vector n(sign*S.x(), sign*S.y(), sign*S.z());
            const scalar a =
                (x0 - C.x())*n.x() + (x1 - C.y())*n.y() + (x2 - C.z())*n.z();
            pl->n = n;
            pl->a = a;
            pl->face = g;
            pl->next = unknownSlot;
            pl += (a > behind);
        }
        const label n = pl - planes_.cdata();
        planes_.setSize(n);
        planeStart_.append(n);      // end of slot s
        return s;
    }

    //- The slot of the cell behind plane j (made if new), or boundarySlot
    label nextSlot(const label j, const point& x, const scalar behind) const
    {
        label next = planes_[j].next;
        if (next == unknownSlot)
        {
            const label g = planes_[j].face;
            const label f = g >= 0 ? g : ~g;
            if (!mesh_.isInternalFace(f))
            {
                next = boundarySlot;
            }
            else
            {
                const label nb =
                    g >= 0 ? mesh_.faceNeighbour()[f] : mesh_.faceOwner()[f];
                next = cellSlot_[nb];
                if (next < 0)
                {
                    next = addSlot(nb, x, behind);
                }
            }
            planes_[j].next = next;
        }
        return next;
    }

    //- Forget the slots of the cells met by findOffsets
    void clearSlots() const
    {
        for (const label c : slotCell_)
        {
            cellSlot_[c] = -1;
        }
        slotCell_.clear();
        planeStart_.clear();
        planes_.clear();
    }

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
        magSf_(mag(mesh.faceAreas())),
        Cf_(mesh.faceCentres()),
        Sf_(mesh.faceAreas()),
        unitSf_(mesh.nFaces(), Zero),
        cellFaceStart_(mesh.nCells() + 1),
        cellSlot_(mesh.nCells(), -1)
    {
        forAll(unitSf_, f)
        {
            // no division by a zero area (a trap under FOAM_SIGFPE)
            if (magSf_[f] > 0)
            {
                unitSf_[f] = (1/magSf_[f])*Sf_[f];
            }
        }

        const cellList& cells = mesh.cells();
        const labelList& own = mesh.faceOwner();
        label q = 0;
        forAll(cells, c)
        {
            cellFaceStart_[c] = q;
            q += cells[c].size();
        }
        cellFaceStart_[cells.size()] = q;
        cellFaces_.setSize(q);
        q = 0;
        forAll(cells, c)
        {
            for (const label f : cells[c])
            {
                cellFaces_[q++] = own[f] == c ? f : ~f;
            }
        }
    }

    //- True if the ball of radius R around p lies inside cell c with a
    //  relative margin: every point of it is then found in c by find()
    //  seeded with c (the face-plane test of walk() with round-off room)
    bool holdsBall(const point& p, const scalar R, const label c) const
    {
        const scalar inner = -R*(1 + 1e-6) - SMALL*mag(p);
        const label q1 = cellFaceStart_[c + 1];
        for (label q = cellFaceStart_[c]; q < q1; ++q)
        {
            // the distance times |Sf| against the margin times |Sf| (no
            // division; the margin is far above the round-off either way)
            const label g = cellFaces_[q];
            const label f = g >= 0 ? g : ~g;
            scalar d = (p - Cf_[f]) & Sf_[f];
            if (g < 0)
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

        // planes of the cells met at x (outward unit normals), once per
        // call; the distances of the points to a skipped plane are all <= 0
        const scalar behind = -R*uMax*(1 + 1e-6);
        clearSlots();
        planeStart_.append(0);
        addSlot(seed, x, behind);
        const label p1 = planeStart_[1];

        // No plane a point can be outside of: all in the seed
        if (p1 == 0)
        {
            result = seed;
            clearSlots();
            return;
        }

        // A ball that crosses one face of the seed only, into a neighbour
        // whose other faces it does not reach (a kernel on a face, not at an
        // edge or corner): the walk takes a point across that face exactly
        // when its distance to it is > 0, and stops there (the neighbour's
        // plane is the same with the sign flipped, exactly).  Not across a
        // boundary face (no slot behind it)
        if (p1 == 1)
        {
            const label s1 = nextSlot(0, x, behind);
            if
            (
                s1 != boundarySlot
             && planeStart_[s1 + 1] == planeStart_[s1] + 1
             && planes_[planeStart_[s1]].face == ~planes_[0].face
            )
            {
                const label nb = slotCell_[s1];
                const scalar a = planes_[0].a;
                const vector n = planes_[0].n;
                forAll(u, k)
                {
                    result[k] = a + R*(u[k] & n) > 0 ? nb : seed;
                }
                clearSlots();
                return;
            }
        }

        // The walk of each sub-point: the farthest plane it is outside of,
        // the first of equals in the cell's face order.  Its first step, in
        // the seed, for all points in one loop without a branch on a
        // distance (the maximum and its plane are selected), so that the
        // tests of one point do not wait for those of the one before; then
        // the points that left the seed, on step by step
        const label nU = u.size();
        exitPlane_.setSize(nU);
        leaving_.setSize(nU);
        label nLeaving = 0;
        for (label k = 0; k < nU; ++k)
        {
            label exitPlane = -1;
            scalar exitDistance = 0;
            for (label j = 0; j < p1; ++j)
            {
                const scalar d = planes_[j].a + R*(u[k] & planes_[j].n);
                const bool out = d > exitDistance;
                exitDistance = out ? d : exitDistance;
                exitPlane = out ? j : exitPlane;
            }
            exitPlane_[k] = exitPlane;
            result[k] = seed;
            leaving_[nLeaving] = k;
            nLeaving += (exitPlane >= 0);
        }

        for (label i = 0; i < nLeaving; ++i)
        {
            // across plane j into the next cell; at most maxWalk cells
            // tested, the seed included
            const label k = leaving_[i];
            label s = 0;
            label j = exitPlane_[k];
            label found = -2;   // -2: not decided here, ask find()
            for (label step = 1; step < maxWalk; ++step)
            {
                s = nextSlot(j, x, behind);
                if (s == boundarySlot)
                {
                    break;
                }
                j = -1;
                scalar exitDistance = 0;
                const label end = planeStart_[s + 1];
                for (label q = planeStart_[s]; q < end; ++q)
                {
                    const scalar d = planes_[q].a + R*(u[k] & planes_[q].n);
                    const bool out = d > exitDistance;
                    exitDistance = out ? d : exitDistance;
                    j = out ? q : j;
                }
                if (j < 0)
                {
                    found = slotCell_[s];
                    break;
                }
            }
            // walls, outside the mesh, long walks: the exact search
            result[k] = found >= -1 ? found : find(x + R*u[k], seed);
        }
        clearSlots();
    }

    //- The cells of findOffsets(x, R, u, uMax, seed, subCells) without
    //  the -1s, each once in the order first met, the number of points in
    //  each, and the number of points in the mesh (their sum).  A cell's
    //  place in the list is found with one read (cellSlot_ between calls
    //  of findOffsets, reset after), not by a search of the list
    label countOffsets
    (
        const point& x,
        const scalar R,
        const UList<vector>& u,
        const scalar uMax,
        const label seed,
        List<label>& subCells,
        DynamicList<label>& cells,
        DynamicList<label>& counts
    ) const
    {
        findOffsets(x, R, u, uMax, seed, subCells);
        cells.clear();
        counts.clear();
        label nIn = 0;
        for (const label c : subCells)
        {
            if (c < 0)
            {
                continue;
            }
            ++nIn;
            label i = cellSlot_[c];
            if (i < 0)
            {
                i = cells.size();
                cellSlot_[c] = i;
                cells.append(c);
                counts.append(0);
            }
            ++counts[i];
        }
        for (const label c : cells)
        {
            cellSlot_[c] = -1;
        }
        return nIn;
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
