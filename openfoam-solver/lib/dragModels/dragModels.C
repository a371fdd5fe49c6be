/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)
\*---------------------------------------------------------------------------*/

#include "dragModel.H"
#include "addToRunTimeSelectionTable.H"
#include "checkedRead.H"
#include "mathematicalConstants.H"

namespace Foam
{
    defineTypeNameAndDebug(dragModel, 0);
    defineRunTimeSelectionTable(dragModel, dictionary);

namespace dragModels
{
    defineTypeNameAndDebug(WenYu, 0);
    addToRunTimeSelectionTable(dragModel, WenYu, dictionary);
    defineTypeNameAndDebug(Gidaspow, 0);
    addToRunTimeSelectionTable(dragModel, Gidaspow, dictionary);
    defineTypeNameAndDebug(DiFelice, 0);
    addToRunTimeSelectionTable(dragModel, DiFelice, dictionary);
}
}


Foam::autoPtr<Foam::dragModel> Foam::dragModel::New(const dictionary& dict)
{
    const word type(dict.get<word>("dragModel"));
    auto cstrIter = dictionaryConstructorTablePtr_->cfind(type);
    if (!cstrIter.found())
    {
        bgk::unknownType(dict, "dragModel", type,
            *dictionaryConstructorTablePtr_);
    }
    return cstrIter()(dict);
}


// * * * * * * * * * * * * * * * * Wen-Yu * * * * * * * * * * * * * * * * * //

Foam::scalar Foam::dragModels::WenYu::CdRe(const scalar Re)
{
    return Re < 1000 ? 24.0*(1.0 + 0.15*::pow(Re, 0.687)) : 0.44*Re;
}


Foam::scalar Foam::dragModels::WenYu::voidageWenYu(const scalar alphac)
{
    return ::pow(alphac, -2.65);
}


Foam::scalar Foam::dragModels::WenYu::betaHatWenYu
(
    scalar alphac, scalar voidage, scalar magUr, scalar d, scalar rhoc,
    scalar muc
)
{
    // beta/(1-a) = 3/4 Cd rho |Ur|/d a^-1.65 = 3/4 (Cd Re) mu/(d^2) a^-2.65
    const scalar Re = alphac*rhoc*magUr*d/muc;
    return 0.75*CdRe(Re)*muc/(d*d)*voidage;
}


// * * * * * * * * * * * * * * * * Gidaspow * * * * * * * * * * * * * * * * //

Foam::dragModels::Gidaspow::Gidaspow(const dictionary& dict)
:
    dragModel(typeName, dict),
    switchAlpha_
    (
        bgk::readScalarInRangeOrDefault
        (
            coeffs_, "switchAlpha", 0.8, 0, 1, true, false
        )
    )
{}


Foam::scalar Foam::dragModels::Gidaspow::betaHat
(
    const scalar alphac, const scalar magUr, const scalar d,
    const scalar rhoc, const scalar muc
) const
{
    return betaHat(alphac, voidage(alphac), magUr, d, rhoc, muc);
}


Foam::scalar Foam::dragModels::Gidaspow::betaHat
(
    const scalar alphac, const scalar voidage, const scalar magUr,
    const scalar d, const scalar rhoc, const scalar muc
) const
{
    if (alphac < switchAlpha_)
    {
        // Ergun: beta/(1-a) = 150 (1-a) mu/(a d^2) + 1.75 rho |Ur|/d
        return 150.0*(1.0 - alphac)*muc/(alphac*d*d) + 1.75*rhoc*magUr/d;
    }
    return WenYu::betaHatWenYu(alphac, voidage, magUr, d, rhoc, muc);
}


// * * * * * * * * * * * * * * * * Di Felice * * * * * * * * * * * * * * * * //

Foam::scalar Foam::dragModels::DiFelice::betaHat
(
    const scalar alphac, const scalar magUr, const scalar d,
    const scalar rhoc, const scalar muc
) const
{
    // beta/(1-a) = 3/4 Cd rho |Ur|/d a^(2-chi)
    //            = 3/4 (Cd Re) mu/(d^2) a^(1-chi),
    // Cd Re = (0.63 sqrt(Re) + 4.8)^2 (finite as Re -> 0)
    const scalar Re = alphac*rhoc*magUr*d/muc;
    const scalar sqrtCdRe = 0.63*::sqrt(Re) + 4.8;
    const scalar lgRe = ::log10(max(Re, VSMALL));
    const scalar chi = 3.7 - 0.65*::exp(-0.5*sqr(1.5 - lgRe));
    return 0.75*sqr(sqrtCdRe)*muc/(d*d)*::pow(alphac, 1.0 - chi);
}
