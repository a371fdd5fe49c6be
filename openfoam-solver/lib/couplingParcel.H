/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::couplingParcel

Description
    One DEM parcel as seen by the CFD side: N_p identical spheres of radius r.

    In  (set by a parcelSource): tag, position, velocity, radius, nParticle,
        density.
    Out (set by parcelCoupling): Ksl, Ugas, Fexplicit, cell, cellVolume,
        alphac.

    Sign convention: the drag force on the parcel is Ksl*(Ugas - velocity)
    [N] with Ksl [kg/s]; the gas receives exactly the opposite force.
    Fexplicit [N] is the explicit (pressure-gradient incl. buoyancy) force
    on the parcel, -N_p V_p grad(p); it does not appear in the gas equation
    (model A, see README.md).

\*---------------------------------------------------------------------------*/

#ifndef couplingParcel_H
#define couplingParcel_H

#include "vector.H"
#include "label.H"
#include "mathematicalConstants.H"

namespace Foam
{

struct couplingParcel
{
    // In (from the DEM side)

        //- Parcel identifier, unique and stable over time
        label tag = -1;

        //- Centre position [m]
        point position = Zero;

        //- Velocity [m/s]
        vector velocity = Zero;

        //- Radius of one physical particle [m]
        scalar radius = 0;

        //- Number of physical particles in the parcel (N_p)
        scalar nParticle = 1;

        //- Particle density [kg/m^3]
        scalar density = 0;


    // Out (to the DEM side)

        //- Momentum exchange coefficient of the whole parcel [kg/s]
        scalar Ksl = 0;

        //- Gas velocity interpolated to the parcel [m/s]
        vector Ugas = Zero;

        //- Explicit force on the parcel (pressure gradient, buoyancy) [N]
        vector Fexplicit = Zero;

        //- CFD cell containing the parcel centre (-1: outside the mesh)
        label cell = -1;

        //- Volume of that cell [m^3]
        scalar cellVolume = 0;

        //- Gas volume fraction at the parcel [-]
        scalar alphac = 1;


    // Derived

        //- Solid volume of the parcel, N_p*4/3*pi*r^3 [m^3]
        scalar volume() const
        {
            return nParticle*4.0/3.0*constant::mathematical::pi
                *radius*radius*radius;
        }

        //- Drag force on the parcel [N]
        vector dragForce() const
        {
            return Ksl*(Ugas - velocity);
        }
};

} // End namespace Foam

#endif
