/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Class
    Foam::parcelCoupling

Description
    CFD-side state of the parcel-gas coupling, configured by
    constant/couplingProperties (all values are echoed at start):

    \verbatim
    parcelSource        staticParcelFile;   // where parcels come from
    voidFractionModel   divided;            // centre | divided
    dragModel           Gidaspow;           // WenYu | Gidaspow | DiFelice
    alphaMin            0.3;                // lower limit of gas fraction
    maxKsl              1e9;                // upper limit of beta [kg/m^3/s]
    packingModel        none;               // none (default) | HarrisCrighton
    packingGradient     compact;            // compact (default) | kernel
    \endverbatim

    Per CFD time step the solver calls, in this order:
      update()              receive parcels, locate them (seeded by the
                            cell the source found), build kernels and theta
      computeKsl(alphaPhic, alphac)
                            gas velocity seen by the parcels, per-parcel
                            Ksl from the current gas state; cell fields Ksl
                            and KslUp
      dragOnGas()           Ksl (U_p - Ugas): the exact reaction of the
                            parcels' drag, for the gas equation
      ... gas solve ...
      evaluate(alphaPhic, alphac, p)
                            per-parcel gas velocity, drag, grad(p) force
                            and packing force; balance written; results
                            sent to the source

    Packing (packingModel, see packingModel.H): with a particle stress
    tau_p(theta) from the cell solid fraction thetaParcels, each parcel's
    Fexplicit gains -N_p V_p grad(tau_p)/theta, grad(tau_p) (Gauss, the
    gradSchemes default) and theta interpolated with the parcel's kernel
    like grad(p), plus (packingGradient compact, the default) the linear
    variation of grad(tau_p) inside the parcel's cell (compact face
    gradients; against odd-even collapse, which the cell-centred gradient
    does not see: with the centre kernel a one-cell-wide settling column
    needs it);  packingGradient kernel leaves that variation out.  The
    kernel choice is for smoothed kernels in bubbling beds: there the
    in-cell variation, held over a coupling window, feeds an oscillation
    of the bed surface that alternates from step to step and grows until
    the pressure drop swings by several bed weights (FCC bed, 2 cm cells,
    1 ms window, divided kernel: from 4 s on; with kernel it stays a
    bubbling bed, validation/benchmarks/packing_gradient.py);
    theta at the parcel is floored at 1e-6 and the packing acceleration
    capped at maxAcceleration (see packingModel.H).  This is a
    particle-particle force: it is not added to the gas equation, which
    gets only the drag reaction.  Written when active: field tauPacking
    [Pa] and postProcessing/bgkParcelCoupling/<t0>/packing.dat (max theta,
    max tau, sum of packing forces, stable coupling window).

    Gas velocity seen by the parcels: the superficial velocity reconstructed
    from the conservative face fluxes alphaPhic, divided by the cell's gas
    fraction (field Ugas).  The solver's cell velocity Uc averages the face
    interstitial velocities phic = alphaPhic/interpolate(alphac); next to a
    jump of alphac (distributor, bed surface) that average is far from the
    flux divided by the cell's own gas fraction (measured: alphac*Uc 40 %
    below the superficial velocity in the bottom bed layer of a packed bed),
    so drag on the parcels there would be too small.

    Fields (written at write times): thetaParcels (solid fraction),
    Ksl [kg/(m^3 s)] (sum over parcels of the kernel-weighted Ksl_p/V).

    Diagnostics: postProcessing/bgkParcelCoupling/<startTime>/coupling.dat
    with the force the particles exert on the gas (the integral of
    dragOnGas()) and the sum of per-parcel drag forces.

    Parallel: each rank couples the parcels its parcelSource hands it
    (parcels located in the local subdomain); the sums written to the
    diagnostics file are reduced over the ranks.  The kernel of the
    'divided' model is cut at processor boundaries (sub-points in another
    subdomain are dropped and the weights renormalised), so 'divided'
    results depend slightly on the decomposition; 'centre' does not.

\*---------------------------------------------------------------------------*/

#ifndef bgkParcelCoupling_H
#define bgkParcelCoupling_H

#include "fvCFD.H"
#include "IOdictionary.H"
#include "OFstream.H"
#include "couplingParcels.H"
#include "parcelSource.H"
#include "dragModel.H"
#include "voidFractionModel.H"
#include "packingModels/packingModel.H"

namespace Foam
{

class parcelCoupling
{
    // Private data

        //- The CFD mesh
        const fvMesh& mesh_;

        //- constant/couplingProperties
        IOdictionary dict_;

        //- Gas density [kg/m^3]
        const dimensionedScalar rhoc_;

        //- Gas kinematic viscosity [m^2/s]
        const dimensionedScalar nuc_;

        //- Minimum gas volume fraction
        const scalar alphaMin_;

        //- Maximum volumetric exchange coefficient beta [kg/(m^3 s)]
        const scalar maxKsl_;

        //- Where the parcels come from
        autoPtr<parcelSource> source_;

        //- How a parcel is spread over cells
        autoPtr<voidFractionModel> voidFraction_;

        //- Drag law
        autoPtr<dragModel> drag_;

        //- Particle stress for parcels without contacts (none: inactive)
        autoPtr<packingModel> packing_;

        //- Point location helper
        cellLocator locator_;

        //- Parcels of the current time step
        couplingParcels parcels_;

        //- The drag law's factor of alphac alone per cell (dragModel::
        //  voidage), valid where voidageStamp_ is stamp_ (this step)
        scalarField cellVoidage_;
        labelList voidageStamp_;
        label stamp_;

        //- Kernels of all parcels in one list (compressed rows): parcel i
        //  has cells kernelCells_[kernelStart_[i] .. kernelStart_[i+1]-1]
        //  with kernelWeights_; no allocation per parcel
        labelList kernelStart_;
        DynamicList<label> kernelCells_;
        DynamicList<scalar> kernelWeights_;

        //- The kernels of the update before (swapped with the above)
        labelList lastStart_;
        DynamicList<label> lastCells_;
        DynamicList<scalar> lastWeights_;

        //- Tag, position and radius of each parcel at the last update: a
        //  parcel unchanged at the same index (a static source, the steps
        //  of a coupling window) keeps its cell and kernel
        labelList lastTag_;
        pointField lastPosition_;
        scalarField lastRadius_;
        labelList lastCell_;

        //- Parcels outside the mesh in the current step
        label nOutside_;

        //- Parcels whose beta hit maxKsl in the current step
        label nLimited_;

        //- Solid volume fraction from parcels
        volScalarField theta_;

        //- Cell exchange coefficient sum_p w Ksl_p / V [kg/(m^3 s)]
        volScalarField Ksl_;

        //- Cell sum_p w Ksl_p U_p / V [kg/(m^2 s^2)]
        volVectorField KslUp_;

        //- Interstitial gas velocity seen by the parcels [m/s]
        volVectorField Ugas_;

        //- Particle stress tau_p(theta) [Pa] (only if packing is active)
        autoPtr<volScalarField> tauPacking_;

        //- Diagnostics file
        autoPtr<OFstream> balanceFile_;

        //- Packing diagnostics file (only if packing is active)
        autoPtr<OFstream> packingFile_;

        //- Stable-window message printed already
        bool packingWindowReported_;

        //- Add grad(tau_p)'s linear variation inside the parcel's cell
        //  (packingGradient compact) or not (kernel)
        bool packingCompact_;

        //- grad(tauPacking) and (compact) its gradient, valid during
        //  evaluate()
        autoPtr<volVectorField> gradTau_;
        autoPtr<volTensorField> gradGradTau_;

        //- Parcels whose packing acceleration was capped in this step
        label nPackingLimited_;

        //- Face unit normals and inv(sum_f SfHat Sf): the factors of the
        //  gas velocity's reconstruction that depend on the mesh alone
        autoPtr<surfaceVectorField> SfHat_;
        autoPtr<volTensorField> invSfSf_;


    // Private Member Functions

        //- Kernel-weighted value of a cell field at parcel i
        template<class Type>
        Type atParcel(const label i, const UList<Type>& cellField) const;

        //- Diagnostics file postProcessing/bgkParcelCoupling/<time>/name
        //  with a comment header (master only; null on the other ranks)
        autoPtr<OFstream> openDiagnosticsFile
        (
            const word& name,
            const string& header
        ) const;

        //- tauPacking from theta, its cell gradient and the gradient of
        //  that from the compact face gradients; sets the largest cell
        //  theta, tau, dtau/dtheta and packing diffusivity of this step
        //  (maxDiffusivity needs this step's Ksl: after computeKsl)
        void updatePackingStress
        (
            scalar& maxTheta,
            scalar& maxTau,
            scalar& maxStiffness,
            scalar& maxDiffusivity
        );

        //- Packing force -N_p V_p grad(tau_p)/theta on located parcel i
        //  [N], acceleration capped; counts capped parcels
        vector packingForce(const label i);

        //- Write packing.dat; print the stable coupling window once
        void writePacking
        (
            const vector& sumPacking,
            scalar maxTheta,
            scalar maxTau,
            scalar maxStiffness,
            scalar maxDiffusivity,
            scalar rhoMin
        );

        //- Ugas = reconstruct(alphaPhic)/alphac
        void updateGasVelocity
        (
            const surfaceScalarField& alphaPhic,
            const volScalarField& alphac
        );

public:

    //- Construct from mesh, gas density and kinematic viscosity
    parcelCoupling
    (
        const fvMesh& mesh,
        const dimensionedScalar& rhoc,
        const dimensionedScalar& nuc
    );

    // Access

        scalar alphaMin() const { return alphaMin_; }
        const packingModel& packing() const { return packing_(); }
        const volScalarField& theta() const { return theta_; }
        const volScalarField& Ksl() const { return Ksl_; }
        const volVectorField& Ugas() const { return Ugas_; }
        const couplingParcels& parcels() const { return parcels_; }

    // Steps (see class description)

        void update();

        void computeKsl
        (
            const surfaceScalarField& alphaPhic,
            const volScalarField& alphac
        );

        //- Drag force density on the gas [kg/(m^2 s^2)]
        tmp<volVectorField> dragOnGas() const;

        void evaluate
        (
            const surfaceScalarField& alphaPhic,
            const volScalarField& alphac,
            const volScalarField& p
        );

        //- Per-parcel output at write times (fields are AUTO_WRITE)
        void write() const;
};

} // End namespace Foam

#endif
