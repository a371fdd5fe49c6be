/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)
\*---------------------------------------------------------------------------*/

#include "parcelSource.H"
#include "checkedRead.H"

namespace Foam
{
    defineTypeNameAndDebug(parcelSource, 0);
    defineRunTimeSelectionTable(parcelSource, dictionary);
}


Foam::parcelSource::parcelSource
(
    const word& type,
    const fvMesh& mesh,
    const dictionary& dict
)
:
    mesh_(mesh),
    coeffs_(dict.subOrEmptyDict(type + "Coeffs"))
{}


Foam::autoPtr<Foam::parcelSource> Foam::parcelSource::New
(
    const fvMesh& mesh,
    const dictionary& dict
)
{
    const word type(dict.get<word>("parcelSource"));

    Info<< "    parcelSource " << type << endl;

    auto cstrIter = dictionaryConstructorTablePtr_->cfind(type);

    if (!cstrIter.found())
    {
        bgk::unknownType(dict, "parcelSource", type,
            *dictionaryConstructorTablePtr_);
    }

    return cstrIter()(mesh, dict);
}
