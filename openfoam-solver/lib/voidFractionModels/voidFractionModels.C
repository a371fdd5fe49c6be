/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)
\*---------------------------------------------------------------------------*/

#include "voidFractionModel.H"
#include "addToRunTimeSelectionTable.H"
#include "checkedRead.H"

namespace Foam
{
    defineTypeNameAndDebug(voidFractionModel, 0);
    defineRunTimeSelectionTable(voidFractionModel, dictionary);

namespace voidFractionModels
{
    defineTypeNameAndDebug(centre, 0);
    addToRunTimeSelectionTable(voidFractionModel, centre, dictionary);
    defineTypeNameAndDebug(divided, 0);
    addToRunTimeSelectionTable(voidFractionModel, divided, dictionary);
}
}


Foam::autoPtr<Foam::voidFractionModel> Foam::voidFractionModel::New
(
    const dictionary& dict
)
{
    const word type(dict.get<word>("voidFractionModel"));
    auto cstrIter = dictionaryConstructorTablePtr_->cfind(type);
    if (!cstrIter.found())
    {
        bgk::unknownType(dict, "voidFractionModel", type,
            *dictionaryConstructorTablePtr_);
    }
    return cstrIter()(dict);
}


void Foam::voidFractionModels::centre::kernel
(
    const cellLocator&,
    const point&,
    const scalar,
    const label centreCell,
    DynamicList<label>& cells,
    DynamicList<scalar>& weights
) const
{
    cells.clear();
    weights.clear();
    cells.append(centreCell);
    weights.append(1.0);
}


Foam::voidFractionModels::divided::divided(const dictionary& dict)
:
    voidFractionModel(typeName, dict),
    nDivisions_(5),
    maxUnitRadius_(0),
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
    )
{
    nDivisions_ = coeffs_.getOrDefault<label>("nDivisions", 5);
    if (nDivisions_ < 1 || nDivisions_ > 20)
    {
        FatalIOErrorInFunction(coeffs_)
            << "Invalid value for keyword 'nDivisions': " << nDivisions_
            << " (expected an integer in [1, 20]) in dictionary "
            << coeffs_.name() << exit(FatalIOError);
    }

    DynamicList<vector> pts;
    const scalar h = 2.0/nDivisions_;
    for (label i = 0; i < nDivisions_; ++i)
    {
        for (label j = 0; j < nDivisions_; ++j)
        {
            for (label k = 0; k < nDivisions_; ++k)
            {
                const vector x
                (
                    -1 + (i + 0.5)*h, -1 + (j + 0.5)*h, -1 + (k + 0.5)*h
                );
                if (magSqr(x) <= 1)
                {
                    pts.append(x);
                }
            }
        }
    }
    unitPoints_.transfer(pts);
    maxUnitRadius_ = 0;
    for (const vector& u : unitPoints_)
    {
        maxUnitRadius_ = max(maxUnitRadius_, mag(u));
    }
}


void Foam::voidFractionModels::divided::kernel
(
    const cellLocator& locator,
    const point& x,
    const scalar r,
    const label centreCell,
    DynamicList<label>& cells,
    DynamicList<scalar>& weights
) const
{
    cells.clear();
    weights.clear();

    const scalar R = max(radiusFactor_*r, smoothingLength_);

    // Kernel inside the centre cell (most parcels, when kernels are smaller
    // than cells): every sub-point would be found there, weight 1
    if (locator.holdsBall(x, R*maxUnitRadius_, centreCell))
    {
        cells.append(centreCell);
        weights.append(1.0);
        return;
    }

    // Sub-points per cell, cells in the order first met (sub-points
    // outside the mesh dropped, weights renormalised)
    const label nIn = locator.countOffsets
    (
        x, R, unitPoints_, maxUnitRadius_, centreCell, subCells_, cells,
        subCounts_
    );
    if (nIn == 0)
    {
        cells.append(centreCell);
        weights.append(1.0);
        return;
    }
    for (const label count : subCounts_)
    {
        weights.append(scalar(count)/nIn);
    }
}


void Foam::voidFractionModels::divided::describe(Ostream& os) const
{
    os  << type() << " (nDivisions " << nDivisions_ << ", "
        << unitPoints_.size() << " sub-points, radiusFactor "
        << radiusFactor_ << ", smoothingLength " << smoothingLength_ << ')';
}
