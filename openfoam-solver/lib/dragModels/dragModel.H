/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::dragModel

Description
    Gas-particle drag law, selected by keyword 'dragModel' of
    constant/couplingProperties.  Coefficients of a model go in an optional
    sub-dictionary <dragModel>Coeffs.

    Every law returns betaHat = beta/(1 - alphac) [kg/(m^3 s)], where beta is
    the usual volumetric interphase momentum-exchange coefficient of the
    two-fluid literature (force per unit mixture volume on the solids =
    beta*(U_gas - U_solid)) written for model A (gas sees -alphac grad p).
    A parcel of solid volume V_s = N_p*4/3*pi*r^3 then has
    Ksl = V_s*betaHat [kg/s].  Writing the per-particle form avoids the
    0/0 of beta/(1-alphac) in dilute cells.

    Available:
      WenYu     Wen & Yu (1966), Cd of Schiller-Naumann, exponent -2.65
      Gidaspow  Ergun (1952) for alphac < switchAlpha (default 0.8),
                Wen-Yu above (Gidaspow 1994)
      DiFelice  Di Felice (1994), exponent chi(Re)

    Re = alphac*rho*|U_gas - U_p|*d/mu in all three.

    A law whose betaHat is a factor of the gas fraction alone times the
    rest (Wen-Yu's alphac^-2.65, also inside Gidaspow) says so with
    factorsVoidage(); the coupling then evaluates voidage(alphac) once per
    cell for the parcels whose kernel is that one cell, and betaHat with
    the factor given is bitwise the betaHat without.

\*---------------------------------------------------------------------------*/

#ifndef bgkDragModel_H
#define bgkDragModel_H

#include "dictionary.H"
#include "autoPtr.H"
#include "runTimeSelectionTables.H"

namespace Foam
{

class dragModel
{
protected:

        //- Sub-dictionary <type>Coeffs (empty if absent)
        const dictionary coeffs_;

public:

    TypeName("dragModel");

    declareRunTimeSelectionTable
    (
        autoPtr,
        dragModel,
        dictionary,
        (const dictionary& dict),
        (dict)
    );

    dragModel(const word& type, const dictionary& dict)
    :
        coeffs_(dict.subOrEmptyDict(type + "Coeffs"))
    {}

    //- Select from keyword 'dragModel' of dict
    static autoPtr<dragModel> New(const dictionary& dict);

    virtual ~dragModel() = default;

    //- beta/(1 - alphac) [kg/(m^3 s)]
    //  \param alphac  gas volume fraction (already limited)
    //  \param magUr   |U_gas - U_particle| (interstitial) [m/s]
    //  \param d       particle diameter [m]
    //  \param rhoc    gas density [kg/m^3]
    //  \param muc     gas dynamic viscosity [Pa s]
    virtual scalar betaHat
    (
        const scalar alphac,
        const scalar magUr,
        const scalar d,
        const scalar rhoc,
        const scalar muc
    ) const = 0;

    //- True if betaHat = voidage(alphac)*(the rest): see voidage()
    virtual bool factorsVoidage() const
    {
        return false;
    }

    //- The factor of betaHat that depends on the gas fraction alone
    //  (laws with factorsVoidage(); 1 for the others)
    virtual scalar voidage(const scalar alphac) const
    {
        return 1;
    }

    //- betaHat with the factor voidage(alphac) given (a law without
    //  factorsVoidage() ignores it)
    virtual scalar betaHat
    (
        const scalar alphac,
        const scalar voidage,
        const scalar magUr,
        const scalar d,
        const scalar rhoc,
        const scalar muc
    ) const
    {
        return betaHat(alphac, magUr, d, rhoc, muc);
    }

    //- Print the model and its coefficients
    virtual void describe(Ostream& os) const
    {
        os << type();
    }
};


namespace dragModels
{

//- Wen & Yu: beta = 3/4 Cd alphac(1-alphac) rho |Ur| / d * alphac^-2.65
class WenYu : public dragModel
{
public:
    TypeName("WenYu");
    WenYu(const dictionary& dict) : dragModel(typeName, dict) {}

    //- Schiller-Naumann Cd*Re (Re < 1000) or 0.44*Re
    static scalar CdRe(const scalar Re);

    //- Wen-Yu's gas-fraction factor alphac^-2.65
    static scalar voidageWenYu(const scalar alphac);

    //- betaHat of Wen-Yu with its factor voidageWenYu(alphac) given
    //  (shared with Gidaspow)
    static scalar betaHatWenYu
    (
        scalar alphac, scalar voidage, scalar magUr, scalar d, scalar rhoc,
        scalar muc
    );

    virtual scalar betaHat
    (
        const scalar alphac, const scalar magUr, const scalar d,
        const scalar rhoc, const scalar muc
    ) const override
    {
        return betaHatWenYu
        (
            alphac, voidageWenYu(alphac), magUr, d, rhoc, muc
        );
    }

    virtual bool factorsVoidage() const override
    {
        return true;
    }

    virtual scalar voidage(const scalar alphac) const override
    {
        return voidageWenYu(alphac);
    }

    virtual scalar betaHat
    (
        const scalar alphac, const scalar voidage, const scalar magUr,
        const scalar d, const scalar rhoc, const scalar muc
    ) const override
    {
        return betaHatWenYu(alphac, voidage, magUr, d, rhoc, muc);
    }
};


//- Gidaspow: Ergun below switchAlpha, Wen-Yu above
//  beta_Ergun = 150 (1-a)^2 mu/(a d^2) + 1.75 (1-a) rho |Ur|/d
class Gidaspow : public dragModel
{
    //- Gas fraction at which the law switches from Ergun to Wen-Yu
    scalar switchAlpha_;

public:
    TypeName("Gidaspow");
    Gidaspow(const dictionary& dict);

    virtual scalar betaHat
    (
        const scalar alphac, const scalar magUr, const scalar d,
        const scalar rhoc, const scalar muc
    ) const override;

    //- Ergun has no power of alphac; Wen-Yu's factor above switchAlpha
    virtual bool factorsVoidage() const override
    {
        return true;
    }

    virtual scalar voidage(const scalar alphac) const override
    {
        return alphac < switchAlpha_ ? 1 : WenYu::voidageWenYu(alphac);
    }

    virtual scalar betaHat
    (
        const scalar alphac, const scalar voidage, const scalar magUr,
        const scalar d, const scalar rhoc, const scalar muc
    ) const override;

    virtual void describe(Ostream& os) const override
    {
        os << type() << " (switchAlpha " << switchAlpha_ << ')';
    }
};


//- Di Felice: beta = 3/4 Cd (1-a) rho |Ur|/d a^(2-chi),
//  Cd = (0.63 + 4.8/sqrt(Re))^2, chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2/2)
class DiFelice : public dragModel
{
public:
    TypeName("DiFelice");
    DiFelice(const dictionary& dict) : dragModel(typeName, dict) {}

    // Its power of alphac depends on Re: no factor of alphac alone
    using dragModel::betaHat;

    virtual scalar betaHat
    (
        const scalar alphac, const scalar magUr, const scalar d,
        const scalar rhoc, const scalar muc
    ) const override;
};

} // End namespace dragModels
} // End namespace Foam

#endif
