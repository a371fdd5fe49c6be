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
                      OpenFOAM's MPPIC particleStressModel HarrisCrighton),
                      up to the switch theta_s = (alphaPacked - eps)
                      / (1 - eps) between the two branches; beyond it see
                      'denseBranch'

    \verbatim
    packingModel        HarrisCrighton;
    HarrisCrightonCoeffs
    {
        alphaPacked     0.6;    // theta_cp, in (0, 1)
        pSolid          10;     // P_s [Pa], > 0
        beta            2;      // exponent, in [1, 10]
        eps             0.05;   // denominator floor, in (0, 1)
        maxAcceleration 100;    // optional [m/s^2], cap of |F_pack|/m_parcel
        denseBranch     linear; // optional: linear (default) or floor
    }
    \endverbatim

    Beyond the switch theta_s.  With 'floor' the stress follows the
    floor branch pSolid theta^beta / (eps (1 - theta)), as OpenFOAM's MPPIC
    does: its stiffness drops at theta_s (by ~10x for the bed cases here),
    so moderate compression pushes cells past alphaPacked, and then grows
    without bound as theta -> 1, so an explicit force held over a window
    becomes unstable in any cell that gets there (a 24 s bubbling-bed run
    passed close pack after ~4.5 s and reached theta ~ 1.9).  With 'linear'
    (the default) the stress continues from theta_s with its slope there,

        tau_p = tau_p(theta_s) + S (theta - theta_s),   S = dtau_p/dtheta(theta_s-),

    the largest stiffness of the first branch: tau_p and its slope are
    continuous, the stiffness is bounded by S for every theta (so the
    stable window below holds in every cell, packed or not), and the stress
    rises faster than the floor branch up to theta ~ 0.9.  Both agree for
    theta <= theta_s.

    Stability.  The force is explicit and, on the DEM side, held over one
    coupling window T.  Compression waves in the parcel phase travel at
    c = sqrt(dtau/dtheta / rho_p); the window must resolve them on the
    mesh, T < dx/c.  On [0, theta_s] dtau/dtheta grows with theta and is
    largest at theta_s, about pSolid alphaPacked^beta / (eps (1 -
    alphaPacked))^2.  maxStiffness() returns that bound (with 'floor', the
    bound for theta <= alphaPacked only); parcelCoupling prints the stable
    window from it.  In a bed, where drag relaxes a parcel's slip within a
    window, a parcel pushed by the stress gradient moves at its drag-limited
    slip instead, and the stress spreads theta as a diffusion with
    coefficient D = theta (dtau/dtheta)/Ksl; a force held over a window is
    an explicit step of it, whose number D T/dx^2 has a bound that falls
    with dx^2.  parcelCoupling writes the largest cell's number per step
    (packing.dat, diffusionNumber, with T the CFD step; a lagged coupling
    holds the force one window longer).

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
#include "Enum.H"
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

    //- Upper bound of dTauDTheta [Pa] (for theta <= alphaPacked, or for
    //  every theta if the model's stiffness is bounded)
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
//  eps (1 - theta)), continued linearly beyond the branch switch by default
class HarrisCrighton : public packingModel
{
public:

    //- The stress beyond the switch between the two branches
    enum class denseBranch
    {
        linear,     //!< tau(theta_s) + S (theta - theta_s): bounded stiffness
        floor       //!< pSolid theta^beta / (eps (1 - theta)) (MPPIC's)
    };

    static const Enum<denseBranch> denseBranchNames;

private:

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

    //- The stress beyond the switch
    denseBranch denseBranch_;

    //- Where the linear continuation starts: the switch theta_s, or
    //  alphaPacked if eps >= alphaPacked (floor branch everywhere)
    scalar thetaLinear_;

    //- The stress and its slope there [Pa]
    scalar tauLinear_;
    scalar slopeLinear_;

    //- The denominator max(alphaPacked - theta, eps (1 - theta))
    scalar denominator(const scalar theta) const;

    //- Harris-Crighton's stress and slope (both branches, no continuation)
    scalar tauHC(const scalar theta) const;
    scalar dTauDThetaHC(const scalar theta) const;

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
