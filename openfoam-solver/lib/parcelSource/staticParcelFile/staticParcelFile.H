/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::parcelSources::staticParcelFile

Description
    Parcels read once from a plain text file in the case; they never move.
    One parcel per line, '#' starts a comment:

        id  x y z  vx vy vz  radius  Np  density

    (SI units).  At every write time the CFD results are written to
    <time>/parcelCoupling, one line per parcel:

        id cell cellVolume alphac Ksl Ugas(3) Fdrag(3) Fexplicit(3)

    In parallel every rank keeps the parcels whose centre lies in its
    subdomain and writes them to processorN/<time>/parcelCoupling.

Usage
    In constant/couplingProperties:
    \verbatim
    parcelSource    staticParcelFile;
    staticParcelFileCoeffs
    {
        file        "constant/parcels";   // relative to the case
    }
    \endverbatim

\*---------------------------------------------------------------------------*/

#ifndef staticParcelFile_H
#define staticParcelFile_H

#include "parcelSource.H"

namespace Foam
{
namespace parcelSources
{

class staticParcelFile
:
    public parcelSource
{
        //- File name (relative to the case, or absolute)
        fileName file_;

        //- The parcels as read
        couplingParcels parcels_;

        //- Parse the file
        void read();

public:

    //- Runtime type information
    TypeName("staticParcelFile");

    //- Construct from mesh and coupling dictionary
    staticParcelFile(const fvMesh& mesh, const dictionary& dict);

    //- Destructor
    virtual ~staticParcelFile() = default;


    // Member Functions

        virtual void receive(couplingParcels& parcels) override;

        //- Nothing to hand back: the results are written at write times
        virtual void send(const couplingParcels&) override
        {}

        virtual void write(const couplingParcels& parcels) const override;
};

} // End namespace parcelSources
} // End namespace Foam

#endif
