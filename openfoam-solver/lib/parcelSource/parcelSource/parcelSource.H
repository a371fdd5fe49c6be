/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::parcelSource

Description
    Abstract provider of DEM parcels for the CFD side, selected at run time
    by the keyword 'parcelSource' of constant/couplingProperties.

    Once per CFD time step the coupling calls
      - receive(parcels): set the number of parcels and their "in" lists
        (tag, position, velocity, radius, nParticle, density; see
        couplingParcels); the parcels may change in number and order
        between calls (they are matched by tag);
      - send(parcels): hand back the "out" lists (Ksl, Ugas, Fexplicit,
        cell, cellVolume) computed on the CFD side.
    write() is called at CFD write times.

    Implementations: staticParcelFile (a parcel list read from the case).
    A message-based DEM link adds another one without touching the solver.

\*---------------------------------------------------------------------------*/

#ifndef parcelSource_H
#define parcelSource_H

#include "fvMesh.H"
#include "dictionary.H"
#include "runTimeSelectionTables.H"
#include "couplingParcels.H"

namespace Foam
{

class parcelSource
{
protected:

        //- The CFD mesh
        const fvMesh& mesh_;

        //- Sub-dictionary <type>Coeffs (empty if absent)
        const dictionary coeffs_;

public:

    //- Runtime type information
    TypeName("parcelSource");

    declareRunTimeSelectionTable
    (
        autoPtr,
        parcelSource,
        dictionary,
        (const fvMesh& mesh, const dictionary& dict),
        (mesh, dict)
    );

    //- Construct from mesh and the coupling dictionary
    parcelSource(const word& type, const fvMesh& mesh, const dictionary& dict);

    //- Select the type named by keyword 'parcelSource' in dict
    static autoPtr<parcelSource> New(const fvMesh& mesh, const dictionary& dict);

    //- Destructor
    virtual ~parcelSource() = default;


    // Member Functions

        //- Fill the input members of the parcels for the coming time step
        virtual void receive(couplingParcels& parcels) = 0;

        //- Hand back the CFD results for the parcels
        virtual void send(const couplingParcels& parcels) = 0;

        //- True if receive() sets each parcel's cell (the local cell
        //  holding its centre, -1 outside this subdomain), so that the
        //  coupling need not search it again; default: false
        virtual bool locatesParcels() const
        {
            return false;
        }

        //- Write (at CFD write times); default: nothing
        virtual void write(const couplingParcels& parcels) const
        {}
};

} // End namespace Foam

#endif
