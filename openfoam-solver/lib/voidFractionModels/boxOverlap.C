/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Description
    voidFractionModel boxOverlap: the exact overlap of an axis-aligned cube
    kernel with axis-aligned box cells (voidFractionModel.H).

\*---------------------------------------------------------------------------*/

#include "voidFractionModel.H"
#include "addToRunTimeSelectionTable.H"
#include "checkedRead.H"

namespace Foam
{
namespace voidFractionModels
{
    defineTypeNameAndDebug(boxOverlap, 0);
    addToRunTimeSelectionTable(voidFractionModel, boxOverlap, dictionary);
}
}


Foam::voidFractionModels::boxOverlap::boxOverlap(const dictionary& dict)
:
    voidFractionModel(typeName, dict),
    radiusFactor_
    (
        bgk::readScalarInRangeOrDefault
        (
            coeffs_, "radiusFactor", 1.0, 0, GREAT, true, false
        )
    ),
    smoothingLength_
    (
        bgk::readScalarInRangeOrDefault
        (
            coeffs_, "smoothingLength", 0.0, 0, GREAT, false, false
        )
    ),
    calls_(0)
{}


void Foam::voidFractionModels::boxOverlap::setBoxes
(
    const polyMesh& mesh
) const
{
    const cellList& cells = mesh.cells();
    const faceList& faces = mesh.faces();
    const pointField& pts = mesh.points();
    const vectorField& Sf = mesh.faceAreas();
    const scalarField& V = mesh.cellVolumes();

    cellBox_.setSize(mesh.nCells());
    forAll(cells, c)
    {
        boundBox bb(boundBox::invertedBox);
        for (const label f : cells[c])
        {
            for (const label p : faces[f])
            {
                bb.add(pts[p]);
            }
            // a face normal to an axis has two zero components, up to the
            // round-off of the points' cross products
            const vector& s = Sf[f];
            const scalar m = mag(s);
            const label axes =
                (mag(s.x()) > 1e-9*m) + (mag(s.y()) > 1e-9*m)
              + (mag(s.z()) > 1e-9*m);
            if (axes != 1)
            {
                FatalErrorInFunction
                    << "voidFractionModel boxOverlap: face " << f
                    << " of cell " << c << " (area vector " << s
                    << ") is not normal to a coordinate axis; the model "
                    << "needs axis-aligned box cells: use divided on this mesh"
                    << exit(FatalError);
            }
        }
        if (mag(V[c] - bb.volume()) > 1e-9*bb.volume())
        {
            FatalErrorInFunction
                << "voidFractionModel boxOverlap: cell " << c << " (volume "
                << V[c] << ") does not fill its bounds " << bb
                << " (volume " << bb.volume() << "); the model needs "
                << "axis-aligned box cells: use divided on this mesh"
                << exit(FatalError);
        }
        cellBox_[c] = bb;
    }
    mark_.setSize(mesh.nCells(), -1);
}


void Foam::voidFractionModels::boxOverlap::kernel
(
    const cellLocator& locator,
    const point& x,
    const scalar r,
    const label centreCell,
    DynamicList<label>& cells,
    DynamicList<scalar>& weights
) const
{
    const polyMesh& mesh = locator.mesh();
    if (cellBox_.size() != mesh.nCells())
    {
        setBoxes(mesh);
    }
    cells.clear();
    weights.clear();

    const scalar h = max(radiusFactor_*r, smoothingLength_);
    const point lo(x - vector(h, h, h));
    const point hi(x + vector(h, h, h));

    // The cells the cube overlaps, found from the centre cell across faces:
    // a cell of no overlap ends the search in its direction (the overlapped
    // cells of a box in a box mesh are face-connected)
    const cellList& meshCells = mesh.cells();
    const labelList& own = mesh.faceOwner();
    const labelList& nei = mesh.faceNeighbour();
    ++calls_;
    front_.clear();
    front_.append(centreCell);
    mark_[centreCell] = calls_;
    scalar total = 0;
    while (front_.size())
    {
        const label c = front_.remove();
        const boundBox& b = cellBox_[c];
        scalar overlap = 1;
        for (direction d = 0; d < vector::nComponents; ++d)
        {
            overlap *=
                max(scalar(0), min(hi[d], b.max()[d]) - max(lo[d], b.min()[d]));
        }
        if (overlap <= 0)
        {
            continue;
        }
        cells.append(c);
        weights.append(overlap);
        total += overlap;
        for (const label f : meshCells[c])
        {
            if (mesh.isInternalFace(f))
            {
                const label n = own[f] == c ? nei[f] : own[f];
                if (mark_[n] != calls_)
                {
                    mark_[n] = calls_;
                    front_.append(n);
                }
            }
        }
    }

    if (total <= 0)
    {
        // a point kernel (h = 0) or a parcel on the mesh's bounds
        cells.clear();
        weights.clear();
        cells.append(centreCell);
        weights.append(1.0);
        return;
    }
    // the part of the cube outside the mesh is dropped (as divided drops its
    // sub-points there) and the weights renormalised
    for (scalar& w : weights)
    {
        w /= total;
    }
}


void Foam::voidFractionModels::boxOverlap::describe(Ostream& os) const
{
    os  << type() << " (radiusFactor " << radiusFactor_
        << ", smoothingLength " << smoothingLength_ << ')';
}
