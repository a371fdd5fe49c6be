/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::couplingParcels

Description
    The DEM parcels of one CFD time step as seen by the CFD side, one list
    per quantity (structure of arrays): parcel i is N_p identical spheres of
    radius r.  Every pass over the parcels reads only the lists it needs,
    and a list of positions or velocities has the layout of the coupling
    message's column (x y z per parcel).

    In  (set by a parcelSource): tag, position, velocity, radius,
        nParticle, density; cell too if the source locates the parcels
        (otherwise it is a search hint, -1: none).
    Out (set by parcelCoupling, for every parcel by the end of its
        evaluate()): cell, cellVolume, alphac, Ksl, Ugas, Fexplicit.

    Sign convention: the drag force on a parcel is Ksl*(Ugas - velocity)
    [N] with Ksl [kg/s]; the gas receives exactly the opposite force.
    Fexplicit [N] is the explicit (pressure-gradient incl. buoyancy) force
    on the parcel, -N_p V_p grad(p); it does not appear in the gas equation
    (model A, see README.md).

\*---------------------------------------------------------------------------*/

#ifndef couplingParcels_H
#define couplingParcels_H

#include "DynamicList.H"
#include "vector.H"
#include "label.H"
#include "mathematicalConstants.H"

namespace Foam
{

class couplingParcels
{
    // In (from the DEM side)

        //- Parcel identifier, unique and stable over time
        DynamicList<label> tag_;

        //- Centre position [m]
        DynamicList<point> position_;

        //- Velocity [m/s]
        DynamicList<vector> velocity_;

        //- Radius of one physical particle [m]
        DynamicList<scalar> radius_;

        //- Number of physical particles in the parcel (N_p)
        DynamicList<scalar> nParticle_;

        //- Particle density [kg/m^3]
        DynamicList<scalar> density_;


    // Out (to the DEM side)

        //- CFD cell containing the parcel centre (-1: outside the mesh)
        DynamicList<label> cell_;

        //- Volume of that cell [m^3]
        DynamicList<scalar> cellVolume_;

        //- Gas volume fraction at the parcel [-]
        DynamicList<scalar> alphac_;

        //- Momentum exchange coefficient of the whole parcel [kg/s]
        DynamicList<scalar> Ksl_;

        //- Gas velocity interpolated to the parcel [m/s]
        DynamicList<vector> Ugas_;

        //- Explicit force on the parcel (pressure gradient, buoyancy) [N]
        DynamicList<vector> Fexplicit_;


public:

    // Size

        label size() const
        {
            return tag_.size();
        }

        bool empty() const
        {
            return tag_.empty();
        }

        //- Set the number of parcels (values of new parcels undefined;
        //  the memory of the lists is kept when they shrink)
        void setSize(const label n)
        {
            tag_.setSize(n);
            position_.setSize(n);
            velocity_.setSize(n);
            radius_.setSize(n);
            nParticle_.setSize(n);
            density_.setSize(n);
            cell_.setSize(n);
            cellVolume_.setSize(n);
            alphac_.setSize(n);
            Ksl_.setSize(n);
            Ugas_.setSize(n);
            Fexplicit_.setSize(n);
        }

        //- Set the in values of parcel i, its cell -1 (unknown); the other
        //  out values are the coupling's to set
        void set
        (
            const label i,
            const label tag,
            const point& position,
            const vector& velocity,
            const scalar radius,
            const scalar nParticle,
            const scalar density
        )
        {
            tag_[i] = tag;
            position_[i] = position;
            velocity_[i] = velocity;
            radius_[i] = radius;
            nParticle_[i] = nParticle;
            density_[i] = density;
            cell_[i] = -1;
        }


    // Access

        labelUList& tag() { return tag_; }
        const labelUList& tag() const { return tag_; }
        UList<point>& position() { return position_; }
        const UList<point>& position() const { return position_; }
        UList<vector>& velocity() { return velocity_; }
        const UList<vector>& velocity() const { return velocity_; }
        scalarUList& radius() { return radius_; }
        const scalarUList& radius() const { return radius_; }
        scalarUList& nParticle() { return nParticle_; }
        const scalarUList& nParticle() const { return nParticle_; }
        scalarUList& density() { return density_; }
        const scalarUList& density() const { return density_; }

        labelUList& cell() { return cell_; }
        const labelUList& cell() const { return cell_; }
        scalarUList& cellVolume() { return cellVolume_; }
        const scalarUList& cellVolume() const { return cellVolume_; }
        scalarUList& alphac() { return alphac_; }
        const scalarUList& alphac() const { return alphac_; }
        scalarUList& Ksl() { return Ksl_; }
        const scalarUList& Ksl() const { return Ksl_; }
        UList<vector>& Ugas() { return Ugas_; }
        const UList<vector>& Ugas() const { return Ugas_; }
        UList<vector>& Fexplicit() { return Fexplicit_; }
        const UList<vector>& Fexplicit() const { return Fexplicit_; }


    // Derived

        //- Solid volume of parcel i, N_p*4/3*pi*r^3 [m^3]
        scalar volume(const label i) const
        {
            const scalar r = radius_[i];
            return nParticle_[i]*4.0/3.0*constant::mathematical::pi*r*r*r;
        }

        //- Drag force on parcel i [N]
        vector dragForce(const label i) const
        {
            return Ksl_[i]*(Ugas_[i] - velocity_[i]);
        }
};

} // End namespace Foam

#endif
