/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::packingModel

Description
    Isotropic particle stress tau_p(theta) [Pa] of MP-PIC codes (Snider
    2001), for parcels without contacts; selected by keyword 'packingModel'
    of constant/couplingProperties (optional, default 'none').  Coefficients
    go in the sub-dictionary <packingModel>Coeffs.

    Each parcel then gets the explicit particle-particle force

        F_pack = - N_p V_p grad(tau_p) / theta         [N]

    (grad(tau_p) and theta interpolated to the parcel with its kernel),
    added to Fexplicit.  It is NOT a gas-particle force: the gas momentum
    equation gets only the drag reaction (model A), see parcelCoupling.

    Available:
      none            no particle stress (default; results unchanged)
      HarrisCrighton  tau_p = pSolid theta^beta
                              / max(alphaPacked - theta, eps (1 - theta))
                      (Harris & Crighton 1994, as in Snider 2001 and in
                      OpenFOAM's MPPIC particleStressModel HarrisCrighton)

    \verbatim
    packingModel        HarrisCrighton;
    HarrisCrightonCoeffs
    {
        alphaPacked     0.6;    // theta_cp, in (0, 1)
        pSolid          10;     // P_s [Pa], > 0
        beta            2;      // exponent, in [1, 10]
        eps             0.05;   // denominator floor, in (0, 1)
        maxAcceleration 100;    // optional [m/s^2], cap of |F_pack|/m_parcel
    }
    \endverbatim

    Stability.  The force is explicit and, on the DEM side, held over one
    coupling window T.  Compression waves in the parcel phase travel at
    c = sqrt(dtau/dtheta / rho_p); the window must resolve them on the
    mesh, T < dx/c.  The floor eps (1 - theta) of the denominator caps the
    stiffness: dtau/dtheta is largest where the two branches meet, about
    pSolid alphaPacked^beta / (eps (1 - alphaPacked))^2, and the stress at
    theta_cp is pSolid alphaPacked^beta / (eps (1 - alphaPacked)).  Beyond
    theta_cp the stress keeps rising, slowly.  maxStiffness() returns the
    cap; parcelCoupling prints the stable window from it.

    Limits of the per-parcel force (parcelCoupling): the stress gradient at a
    parcel is the kernel-interpolated cell gradient plus a linear variation
    inside the parcel's cell (from the compact face-normal gradients), so
    that a dense cell between looser ones expands (the cell-centred Gauss
    gradient alone is blind to odd-even modes, into which parcels without
    contacts collapse); and the acceleration |F_pack|/(N_p m_p) is capped at
    maxAcceleration (lone parcels in a nearly empty cell next to a dense one
    would otherwise get grad(tau)/theta with theta ~ 0).

\*---------------------------------------------------------------------------*/

#ifndef bgkPackingModel_H
#define bgkPackingModel_H

#include "dictionary.H"
#include "autoPtr.H"
#include "runTimeSelectionTables.H"

namespace Foam
{

class packingModel
{
protected:

        //- Sub-dictionary <type>Coeffs (empty if absent)
        const dictionary coeffs_;

public:

    TypeName("packingModel");

    declareRunTimeSelectionTable
    (
        autoPtr,
        packingModel,
        dictionary,
        (const dictionary& dict),
        (dict)
    );

    packingModel(const word& type, const dictionary& dict);

    //- Select from keyword 'packingModel' of dict (default none)
    static autoPtr<packingModel> New(const dictionary& dict);

    virtual ~packingModel() = default;

    //- False for 'none': parcelCoupling then skips the force entirely
    virtual bool active() const = 0;

    //- Particle stress tau_p(theta) [Pa]
    virtual scalar tau(const scalar theta) const = 0;

    //- d tau_p / d theta [Pa]
    virtual scalar dTauDTheta(const scalar theta) const = 0;

    //- Upper bound of dTauDTheta for theta <= alphaPacked [Pa]
    virtual scalar maxStiffness() const = 0;

    //- Cap of the packing acceleration of a parcel [m/s^2]
    virtual scalar maxAcceleration() const = 0;

    //- Print the model and its coefficients
    virtual void describe(Ostream& os) const
    {
        os << type();
    }
};


namespace packingModels
{

//- No particle stress
class none : public packingModel
{
public:
    TypeName("none");
    none(const dictionary& dict) : packingModel(typeName, dict) {}

    virtual bool active() const override { return false; }
    virtual scalar tau(const scalar) const override { return 0; }
    virtual scalar dTauDTheta(const scalar) const override { return 0; }
    virtual scalar maxStiffness() const override { return 0; }
    virtual scalar maxAcceleration() const override { return 0; }
};


//- Harris & Crighton: pSolid theta^beta / max(alphaPacked - theta,
//  eps (1 - theta))
class HarrisCrighton : public packingModel
{
    //- Close-pack solid fraction theta_cp
    scalar alphaPacked_;

    //- Stress coefficient P_s [Pa]
    scalar pSolid_;

    //- Exponent of theta
    scalar beta_;

    //- Floor of the denominator, as a fraction of (1 - theta)
    scalar eps_;

    //- Cap of the packing acceleration [m/s^2]
    scalar maxAcceleration_;

    //- The denominator max(alphaPacked - theta, eps (1 - theta))
    scalar denominator(const scalar theta) const;

public:
    TypeName("HarrisCrighton");
    HarrisCrighton(const dictionary& dict);

    virtual bool active() const override { return true; }
    virtual scalar tau(const scalar theta) const override;
    virtual scalar dTauDTheta(const scalar theta) const override;
    virtual scalar maxStiffness() const override;
    virtual scalar maxAcceleration() const override
    {
        return maxAcceleration_;
    }
    virtual void describe(Ostream& os) const override;
};

} // End namespace packingModels
} // End namespace Foam

#endif
