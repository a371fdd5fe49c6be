/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)
\*---------------------------------------------------------------------------*/

#include "packingModel.H"
#include "addToRunTimeSelectionTable.H"
#include "checkedRead.H"

namespace Foam
{
    defineTypeNameAndDebug(packingModel, 0);
    defineRunTimeSelectionTable(packingModel, dictionary);

namespace packingModels
{
    defineTypeNameAndDebug(none, 0);
    addToRunTimeSelectionTable(packingModel, none, dictionary);
    defineTypeNameAndDebug(HarrisCrighton, 0);
    addToRunTimeSelectionTable(packingModel, HarrisCrighton, dictionary);
}
}


const Foam::Enum<Foam::packingModels::HarrisCrighton::denseBranch>
Foam::packingModels::HarrisCrighton::denseBranchNames
({
    { denseBranch::linear, "linear" },
    { denseBranch::floor, "floor" },
});


Foam::packingModel::packingModel(const word& type, const dictionary& dict)
:
    coeffs_(dict.subOrEmptyDict(type + "Coeffs"))
{}


Foam::autoPtr<Foam::packingModel> Foam::packingModel::New
(
    const dictionary& dict
)
{
    const word type(dict.getOrDefault<word>("packingModel", "none"));
    auto cstrIter = dictionaryConstructorTablePtr_->cfind(type);
    if (!cstrIter.found())
    {
        bgk::unknownType(dict, "packingModel", type,
            *dictionaryConstructorTablePtr_);
    }
    return cstrIter()(dict);
}


// * * * * * * * * * * * * * * Harris-Crighton * * * * * * * * * * * * * * * //

Foam::packingModels::HarrisCrighton::HarrisCrighton(const dictionary& dict)
:
    packingModel(typeName, dict),
    alphaPacked_
    (
        bgk::readScalarInRange(coeffs_, "alphaPacked", 0, 1, true, true)
    ),
    pSolid_(bgk::readScalarInRange(coeffs_, "pSolid", 0, GREAT, true, false)),
    beta_(bgk::readScalarInRange(coeffs_, "beta", 1, 10)),
    eps_(bgk::readScalarInRange(coeffs_, "eps", 0, 1, true, true)),
    maxAcceleration_
    (
        bgk::readScalarInRangeOrDefault
        (
            coeffs_, "maxAcceleration", 100, 0, GREAT, true, false
        )
    ),
    denseBranch_
    (
        denseBranchNames.getOrDefault
        (
            "denseBranch", coeffs_, denseBranch::linear
        )
    ),
    thetaLinear_(alphaPacked_),
    tauLinear_(0),
    slopeLinear_(0)
{
    // The slope of the first branch grows with theta: its largest value is
    // the left limit at the switch, where the floor takes over
    const scalar thetaSwitch = (alphaPacked_ - eps_)/(1 - eps_);
    if (thetaSwitch > 0)
    {
        const scalar d = alphaPacked_ - thetaSwitch;
        thetaLinear_ = thetaSwitch;
        slopeLinear_ =
            pSolid_
           *(beta_*::pow(thetaSwitch, beta_ - 1)*d + ::pow(thetaSwitch, beta_))
           /(d*d);
    }
    else
    {
        slopeLinear_ = dTauDThetaHC(alphaPacked_);
    }
    tauLinear_ = tauHC(thetaLinear_);
}


Foam::scalar Foam::packingModels::HarrisCrighton::denominator
(
    const scalar theta
) const
{
    return max(alphaPacked_ - theta, max(eps_*(1 - theta), SMALL));
}


Foam::scalar Foam::packingModels::HarrisCrighton::tauHC
(
    const scalar theta
) const
{
    const scalar t = max(theta, scalar(0));
    return pSolid_*::pow(t, beta_)/denominator(t);
}


Foam::scalar Foam::packingModels::HarrisCrighton::tau
(
    const scalar theta
) const
{
    if (denseBranch_ == denseBranch::linear && theta > thetaLinear_)
    {
        return tauLinear_ + slopeLinear_*(theta - thetaLinear_);
    }
    return tauHC(theta);
}


Foam::scalar Foam::packingModels::HarrisCrighton::dTauDTheta
(
    const scalar theta
) const
{
    if (denseBranch_ == denseBranch::linear && theta > thetaLinear_)
    {
        return slopeLinear_;
    }
    return dTauDThetaHC(theta);
}


Foam::scalar Foam::packingModels::HarrisCrighton::dTauDThetaHC
(
    const scalar theta
) const
{
    // d/dtheta [theta^beta/d] = (beta theta^(beta-1) d - theta^beta d')/d^2,
    // d' = -1 on the first branch, -eps on the floor (no division by theta)
    const scalar t = max(theta, scalar(0));
    const scalar d = denominator(t);
    const scalar dPrime = (alphaPacked_ - t >= eps_*(1 - t)) ? -1 : -eps_;
    return
        pSolid_*(beta_*::pow(t, beta_ - 1)*d - ::pow(t, beta_)*dPrime)
       /(d*d);
}


Foam::scalar Foam::packingModels::HarrisCrighton::maxStiffness() const
{
    // Linear: the slope of the continuation bounds every theta.  Floor: the
    // slope grows with theta on each branch, so on [0, alphaPacked] the
    // largest values are just below the switch and at alphaPacked
    if (denseBranch_ == denseBranch::linear)
    {
        return slopeLinear_;
    }
    return max(slopeLinear_, dTauDThetaHC(alphaPacked_));
}


void Foam::packingModels::HarrisCrighton::describe(Ostream& os) const
{
    os  << type() << " (alphaPacked " << alphaPacked_ << ", pSolid "
        << pSolid_ << " Pa, beta " << beta_ << ", eps " << eps_
        << ", maxAcceleration " << maxAcceleration_ << " m/s^2"
        << ", denseBranch " << denseBranchNames[denseBranch_]
        << "; tau(alphaPacked) " << tau(alphaPacked_)
        << " Pa, max dtau/dtheta " << maxStiffness() << " Pa)";
}
