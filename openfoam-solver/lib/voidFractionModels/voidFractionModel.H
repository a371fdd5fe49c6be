/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::voidFractionModel

Description
    How a parcel is spread over CFD cells, selected by keyword
    'voidFractionModel' of constant/couplingProperties.  A model returns a
    kernel: cells c_k and weights w_k (sum 1).  The same kernel is used
      - to distribute the parcel's solid volume (volume fraction),
      - to distribute its Ksl and Ksl*U_p (momentum source), and
      - to interpolate gas velocity, gas fraction and grad(p) to the parcel,
    so the momentum given to the gas is exactly minus the sum of the
    per-parcel drag forces.

    Available:
      centre    all of the parcel in the cell containing its centre
      divided   the parcel's kernel sphere (radius R = max(radiusFactor*r,
                smoothingLength)) cut into nDivisions^3 equal sub-cubes;
                the sub-cube centres inside the sphere are located in cells
                (CFDEM's "divided" idea; with R of a cell size it is the
                smoothed variant).  Sub-points outside the mesh are dropped
                and the weights renormalised.
      boxOverlap  the cube [x - h, x + h]^3, h = max(radiusFactor*r,
                smoothingLength), cut exactly by the cells: w_k is the
                volume of the cube inside cell k over that inside the mesh.
                For meshes of axis-aligned box cells (blockMesh without
                grading distortion, checked at the first kernel).  Unlike
                divided's sub-points, its weights are continuous in x: a
                parcel moving across a face moves its volume between cells
                smoothly, not in steps of one sub-point, so the volume
                fraction's time derivative in the gas continuity carries no
                sampling noise of the kernel itself.
    \verbatim
    voidFractionModel   divided;
    dividedCoeffs
    {
        nDivisions      5;      // sub-cubes per kernel diameter
        radiusFactor    1;      // R/r
        smoothingLength 0;      // [m], lower bound of R
    }
    voidFractionModel   boxOverlap;
    boxOverlapCoeffs
    {
        radiusFactor    1;      // h/r
        smoothingLength 0.01;   // [m], lower bound of the half side h
    }
    \endverbatim

\*---------------------------------------------------------------------------*/

#ifndef bgkVoidFractionModel_H
#define bgkVoidFractionModel_H

#include "cellLocator.H"
#include "point.H"
#include "DynamicList.H"
#include "dictionary.H"
#include "autoPtr.H"
#include "runTimeSelectionTables.H"

namespace Foam
{

class voidFractionModel
{
protected:

        //- Sub-dictionary <type>Coeffs (empty if absent)
        const dictionary coeffs_;

public:

    TypeName("voidFractionModel");

    declareRunTimeSelectionTable
    (
        autoPtr,
        voidFractionModel,
        dictionary,
        (const dictionary& dict),
        (dict)
    );

    voidFractionModel(const word& type, const dictionary& dict)
    :
        coeffs_(dict.subOrEmptyDict(type + "Coeffs"))
    {}

    static autoPtr<voidFractionModel> New(const dictionary& dict);

    virtual ~voidFractionModel() = default;

    //- Kernel of a parcel of particle radius r whose centre x is in cell
    //  centreCell (>= 0)
    virtual void kernel
    (
        const cellLocator& locator,
        const point& x,
        const scalar r,
        const label centreCell,
        DynamicList<label>& cells,
        DynamicList<scalar>& weights
    ) const = 0;

    //- True if every kernel is its centre cell with weight 1 (no need to
    //  call kernel())
    virtual bool centreOnly() const
    {
        return false;
    }

    virtual void describe(Ostream& os) const
    {
        os << type();
    }
};


namespace voidFractionModels
{

class centre : public voidFractionModel
{
public:
    TypeName("centre");
    centre(const dictionary& dict) : voidFractionModel(typeName, dict) {}

    virtual void kernel
    (
        const cellLocator&, const point&, const scalar,
        const label centreCell,
        DynamicList<label>& cells, DynamicList<scalar>& weights
    ) const override;

    virtual bool centreOnly() const override
    {
        return true;
    }
};


class divided : public voidFractionModel
{
    //- Sub-cubes per kernel diameter
    label nDivisions_;

    //- Largest distance of a sub-point from the centre, unit sphere
    scalar maxUnitRadius_;

    //- Kernel radius / particle radius
    scalar radiusFactor_;

    //- Lower bound of the kernel radius [m]
    scalar smoothingLength_;

    //- Sub-cube centres inside the unit sphere
    List<vector> unitPoints_;

    //- Cells of the sub-points of the current parcel, and the number of
    //  sub-points in each cell of its kernel (work space)
    mutable List<label> subCells_;
    mutable DynamicList<label> subCounts_;

public:
    TypeName("divided");
    divided(const dictionary& dict);

    virtual void kernel
    (
        const cellLocator&, const point& x, const scalar r,
        const label centreCell,
        DynamicList<label>& cells, DynamicList<scalar>& weights
    ) const override;

    virtual void describe(Ostream& os) const override;
};

class boxOverlap : public voidFractionModel
{
    //- Half side of the cube / particle radius
    scalar radiusFactor_;

    //- Lower bound of the half side [m]
    scalar smoothingLength_;

    //- Bounds of each cell (axis-aligned boxes), set at the first kernel
    mutable List<boundBox> cellBox_;

    //- Mark of the cells met by the current kernel (its call number), so
    //  nothing is reset per parcel
    mutable labelList mark_;
    mutable label calls_;

    //- Cells still to visit (work space)
    mutable DynamicList<label> front_;

    //- The cell bounds; FatalError unless every cell is an axis-aligned
    //  box (its volume that of its bounds, its faces normal to an axis)
    void setBoxes(const polyMesh& mesh) const;

public:
    TypeName("boxOverlap");
    boxOverlap(const dictionary& dict);

    virtual void kernel
    (
        const cellLocator&, const point& x, const scalar r,
        const label centreCell,
        DynamicList<label>& cells, DynamicList<scalar>& weights
    ) const override;

    virtual void describe(Ostream& os) const override;
};

} // End namespace voidFractionModels
} // End namespace Foam

#endif
