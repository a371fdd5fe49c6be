/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)
\*---------------------------------------------------------------------------*/

#include "parcelCoupling.H"
#include "checkedRead.H"
#include "fvcGrad.H"
#include "fvmSup.H"
#include "fvcSnGrad.H"
#include "fvcSurfaceIntegrate.H"
#include "surfaceInterpolate.H"

// * * * * * * * * * * * * Private Member Functions  * * * * * * * * * * * //

template<class Type>
Type Foam::parcelCoupling::atParcel
(
    const label i,
    const UList<Type>& cellField
) const
{
    Type v = Zero;
    for (label k = kernelStart_[i]; k < kernelStart_[i + 1]; ++k)
    {
        v += kernelWeights_[k]*cellField[kernelCells_[k]];
    }
    return v;
}


Foam::autoPtr<Foam::OFstream> Foam::parcelCoupling::openDiagnosticsFile
(
    const word& name,
    const string& header
) const
{
    if (!Pstream::master())
    {
        return nullptr;
    }
    const fileName dir
    (
        mesh_.time().globalPath()/"postProcessing"/"bgkParcelCoupling"
       /mesh_.time().timeName()
    );
    mkDir(dir);
    autoPtr<OFstream> file(new OFstream(dir/name));
    file().precision(12);
    file() << "# " << header.c_str() << nl;
    return file;
}


void Foam::parcelCoupling::updatePackingStress
(
    scalar& maxTheta,
    scalar& maxTau,
    scalar& maxStiffness,
    scalar& maxDiffusivity
)
{
    volScalarField& tau = tauPacking_();
    const scalarField& theta = theta_.primitiveField();
    const scalarField& Ksl = Ksl_.primitiveField();
    scalarField& tauI = tau.primitiveFieldRef();
    maxTheta = 0;
    maxTau = 0;
    maxStiffness = 0;
    maxDiffusivity = 0;
    forAll(tauI, c)
    {
        tauI[c] = packing_->tau(theta[c]);
        const scalar stiffness = packing_->dTauDTheta(theta[c]);
        maxTheta = max(maxTheta, theta[c]);
        maxTau = max(maxTau, tauI[c]);
        maxStiffness = max(maxStiffness, stiffness);
        // Parcels pushed by a stress gradient move at their drag-limited
        // slip, theta w = -grad(tau)/betaHat with Ksl = theta betaHat, so
        // the stress spreads theta as a diffusion with coefficient
        // theta (dtau/dtheta)/Ksl
        if (Ksl[c] > 0)
        {
            maxDiffusivity = max(maxDiffusivity, theta[c]*stiffness/Ksl[c]);
        }
    }
    tau.correctBoundaryConditions();
    reduce(maxTheta, maxOp<scalar>());
    reduce(maxTau, maxOp<scalar>());
    reduce(maxStiffness, maxOp<scalar>());
    reduce(maxDiffusivity, maxOp<scalar>());

    gradTau_.reset(new volVectorField("gradTauPacking", fvc::grad(tau)));
    if (!packingCompact_)
    {
        return;
    }

    // Face gradient: compact normal part snGrad(tau), tangential part
    // interpolated; its Gauss divergence (1/V) sum_f S_f g_f is the
    // gradient of grad(tau) in the cell.  Unlike grad(grad(tau)) it sees
    // odd-even modes of tau.
    const surfaceVectorField n(mesh_.Sf()/mesh_.magSf());
    surfaceVectorField gf(fvc::interpolate(gradTau_()));
    gf += n*(fvc::snGrad(tau) - (n & gf));
    // On walls/inlets/outlets the face value is the cell's gradient
    // (one-sided): with zeroGradient tau the wall snGrad is 0, which would
    // leave the parcels next to a wall without support
    surfaceVectorField::Boundary& gfb = gf.boundaryFieldRef();
    forAll(gfb, patchi)
    {
        if (!gfb[patchi].coupled())
        {
            gfb[patchi] = gradTau_().boundaryField()[patchi].patchInternalField();
        }
    }
    gradGradTau_.reset
    (
        new volTensorField
        (
            "gradGradTauPacking",
            fvc::surfaceIntegrate(mesh_.Sf()*gf)
        )
    );
}


Foam::vector Foam::parcelCoupling::packingForce(const label i)
{
    const label celli = parcels_.cell()[i];

    // Stress gradient at the parcel: kernel interpolation of the cell
    // gradient (as grad p) plus its linear variation inside the parcel's
    // cell
    vector g = atParcel(i, gradTau_().primitiveField());
    if (packingCompact_)
    {
        g += (parcels_.position()[i] - mesh_.C()[celli]) & gradGradTau_()[celli];
    }

    // theta at the parcel includes the parcel's own volume, so it is > 0;
    // the floor only guards against round-off in a dilute kernel
    const scalar thetaP =
        max(atParcel(i, theta_.primitiveField()), scalar(1e-6));
    const scalar Vs = parcels_.volume(i);
    vector F = -Vs*g/thetaP;

    // Acceleration cap (lone parcels next to a dense cell)
    const scalar Fmax = packing_->maxAcceleration()*Vs*parcels_.density()[i];
    const scalar magF = mag(F);
    if (magF > Fmax)
    {
        F *= Fmax/magF;
        ++nPackingLimited_;
    }
    return F;
}


void Foam::parcelCoupling::writePacking
(
    const vector& sumPacking,
    scalar maxTheta,
    scalar maxTau,
    scalar maxStiffness,
    scalar maxDiffusivity,
    scalar rhoMin
)
{
    // Compression waves of the parcel phase, c = sqrt(dtau/dtheta/rho_p),
    // must be resolved by the coupling window: T < dx/c
    reduce(rhoMin, minOp<scalar>());
    const label nCapped = returnReduce(nPackingLimited_, sumOp<label>());
    const scalar dx = Foam::cbrt(gMin(mesh_.V()));
    // The force held over a step is an explicit diffusion step of theta:
    // its number D deltaT/dx^2, whose bound falls with dx^2 (the window's
    // bound above falls with dx only)
    const scalar diffusionNumber =
        maxDiffusivity*mesh_.time().deltaTValue()/sqr(dx);
    // no parcels (rhoMin = GREAT): no stable-window bound; GREAT/VSMALL
    // would overflow (a floating-point trap under FOAM_SIGFPE)
    const scalar windowNow =
        rhoMin < GREAT
      ? dx*Foam::sqrt(rhoMin/max(maxStiffness, VSMALL))
      : GREAT;

    if (!packingWindowReported_ && rhoMin < GREAT)
    {
        packingWindowReported_ = true;
        const scalar windowCap =
            dx*Foam::sqrt(rhoMin/max(packing_->maxStiffness(), VSMALL));
        Info<< "bgkParcelCoupling: packing force is explicit and held over"
            << " a coupling window T; stable for T < dx/c with"
            << " c = sqrt(dtau/dtheta/rho_p): dx " << dx << " m, rho_p "
            << rhoMin << " kg/m^3, T < " << windowCap
            << " s while dtau/dtheta <= " << packing_->maxStiffness()
            << " Pa" << endl;
        if (mesh_.time().deltaTValue() > windowCap)
        {
            WarningInFunction
                << "CFD deltaT " << mesh_.time().deltaTValue()
                << " s (a lower bound of the coupling window) exceeds the"
                << " stable window " << windowCap << " s of the packing"
                << " force; reduce deltaT/couplingInterval or raise eps"
                << endl;
        }
    }

    if (packingFile_.valid())
    {
        packingFile_()
            << mesh_.time().timeName() << ' ' << maxTheta << ' ' << maxTau
            << ' ' << maxStiffness << ' ' << sumPacking.x() << ' '
            << sumPacking.y() << ' ' << sumPacking.z() << ' ' << windowNow
            << ' ' << nCapped << ' ' << diffusionNumber << endl;
    }
}


// * * * * * * * * * * * * * * * * Constructor  * * * * * * * * * * * * * * //

Foam::parcelCoupling::parcelCoupling
(
    const fvMesh& mesh,
    const dimensionedScalar& rhoc,
    const dimensionedScalar& nuc
)
:
    mesh_(mesh),
    dict_
    (
        IOobject
        (
            "couplingProperties",
            mesh.time().constant(),
            mesh,
            IOobject::MUST_READ_IF_MODIFIED,
            IOobject::NO_WRITE
        )
    ),
    rhoc_(rhoc),
    nuc_(nuc),
    alphaMin_(bgk::readScalarInRange(dict_, "alphaMin", 0, 1, true, true)),
    maxKsl_(bgk::readScalarInRange(dict_, "maxKsl", 0, GREAT, true, false)),
    source_(),
    voidFraction_(),
    drag_(),
    packing_(),
    locator_(mesh),
    parcels_(),
    cellVoidage_(),
    voidageStamp_(),
    stamp_(0),
    nOutside_(0),
    nLimited_(0),
    theta_
    (
        IOobject
        (
            "thetaParcels",
            mesh.time().timeName(),
            mesh,
            IOobject::NO_READ,
            IOobject::AUTO_WRITE
        ),
        mesh,
        dimensionedScalar(dimless, Zero),
        zeroGradientFvPatchScalarField::typeName
    ),
    Ksl_
    (
        IOobject
        (
            "Ksl",
            mesh.time().timeName(),
            mesh,
            IOobject::NO_READ,
            IOobject::AUTO_WRITE
        ),
        mesh,
        dimensionedScalar(dimDensity/dimTime, Zero),
        zeroGradientFvPatchScalarField::typeName
    ),
    KslUp_
    (
        IOobject
        (
            "KslUp",
            mesh.time().timeName(),
            mesh,
            IOobject::NO_READ,
            IOobject::NO_WRITE
        ),
        mesh,
        dimensionedVector(dimDensity*dimVelocity/dimTime, Zero),
        zeroGradientFvPatchVectorField::typeName
    ),
    Ugas_
    (
        IOobject
        (
            "Ugas",
            mesh.time().timeName(),
            mesh,
            IOobject::NO_READ,
            IOobject::AUTO_WRITE
        ),
        mesh,
        dimensionedVector(dimVelocity, Zero),
        zeroGradientFvPatchVectorField::typeName
    ),
    tauPacking_(),
    balanceFile_(),
    packingFile_(),
    packingWindowReported_(false),
    packingCompact_(true),
    gradTau_(),
    gradGradTau_(),
    nPackingLimited_(0),
    SfHat_(),
    invSfSf_()
{
    if (!(rhoc_.value() > 0) || !(nuc_.value() > 0))
    {
        FatalErrorInFunction
            << "Gas density and viscosity must be > 0, got rho "
            << rhoc_.value() << ", nu " << nuc_.value() << exit(FatalError);
    }

    Info<< "bgkParcelCoupling: " << dict_.objectPath() << nl
        << "    alphaMin          " << alphaMin_ << nl
        << "    maxKsl            " << maxKsl_ << " kg/(m^3 s)" << nl
        << "    rho (gas)         " << rhoc_.value() << " kg/m^3" << nl
        << "    nu (gas)          " << nuc_.value() << " m^2/s" << endl;

    source_ = parcelSource::New(mesh, dict_);
    voidFraction_ = voidFractionModel::New(dict_);
    drag_ = dragModel::New(dict_);
    packing_ = packingModel::New(dict_);
    {
        const word scheme
        (
            dict_.getOrDefault<word>("packingGradient", "compact")
        );
        if (scheme != "compact" && scheme != "kernel")
        {
            FatalIOErrorInFunction(dict_)
                << "Invalid value for keyword 'packingGradient': " << scheme
                << " (expected compact or kernel) in dictionary "
                << dict_.name() << exit(FatalIOError);
        }
        packingCompact_ = scheme == "compact";
    }

    Info<< "    voidFractionModel ";
    voidFraction_->describe(Info);
    Info<< nl << "    dragModel         ";
    drag_->describe(Info);
    Info<< nl << "    packingModel      ";
    packing_->describe(Info);
    if (packing_->active())
    {
        Info<< nl << "    packingGradient   "
            << (packingCompact_ ? "compact" : "kernel");
    }
    Info<< nl << endl;

    balanceFile_ = openDiagnosticsFile
    (
        "coupling.dat",
        "time nParcels nOutside nLimited solidVolume[m3]"
        " FgasFromParticles_x _y _z[N] sumParcelDrag_x _y _z[N]"
        " sumParcelFexplicit_x _y _z[N]"
    );

    if (packing_->active())
    {
        // Same patch types as thetaParcels (zeroGradient; constraint
        // patches such as cyclic keep their own type)
        tauPacking_.reset(new volScalarField("tauPacking", theta_));
        tauPacking_().writeOpt() = IOobject::AUTO_WRITE;
        tauPacking_().dimensions().reset(dimPressure);
        packingFile_ = openDiagnosticsFile
        (
            "packing.dat",
            "time maxTheta maxTauPacking[Pa] maxDTauDTheta[Pa]"
            " sumPackingForce_x _y _z[N] stableWindow[s] nAccelerationCapped"
            " diffusionNumber"
        );
    }
}


// * * * * * * * * * * * * * * * Member Functions  * * * * * * * * * * * * * //

void Foam::parcelCoupling::update()
{
    source_->receive(parcels_);

    const label n = parcels_.size();
    nOutside_ = 0;

    const scalarField& V = mesh_.V();
    scalarField& theta = theta_.primitiveFieldRef();
    theta = 0;

    // The kernels of the last update, to copy from for unchanged parcels;
    // both buffers keep their memory from one update to the next
    kernelStart_.swap(lastStart_);
    kernelCells_.swap(lastCells_);
    kernelWeights_.swap(lastWeights_);
    const labelList& lastStart = lastStart_;
    const DynamicList<label>& lastCells = lastCells_;
    const DynamicList<scalar>& lastWeights = lastWeights_;
    kernelStart_.setSize(n + 1);
    kernelCells_.clear();
    kernelWeights_.clear();

    DynamicList<label> cells;
    DynamicList<scalar> weights;
    const bool located = source_->locatesParcels();
    const bool centreOnly = voidFraction_->centreOnly();

    // last* are compared and updated in the same pass: index i is read
    // before it is overwritten, entries from nLast on are new
    const label nLast = lastTag_.size();
    lastTag_.setSize(n);
    lastPosition_.setSize(n);
    lastRadius_.setSize(n);
    lastCell_.setSize(n);

    const labelUList& tag = parcels_.tag();
    const UList<point>& position = parcels_.position();
    const scalarUList& radius = parcels_.radius();
    labelUList& cell = parcels_.cell();
    scalarUList& cellVolume = parcels_.cellVolume();

    for (label i = 0; i < n; ++i)
    {
        kernelStart_[i] = kernelCells_.size();

        if
        (
            i < nLast
         && lastTag_[i] == tag[i]
         && lastPosition_[i] == position[i]
         && lastRadius_[i] == radius[i]
        )
        {
            // Unchanged parcel: its location and kernel stay
            cell[i] = lastCell_[i];
            for (label k = lastStart[i]; k < lastStart[i + 1]; ++k)
            {
                kernelCells_.append(lastCells[k]);
                kernelWeights_.append(lastWeights[k]);
            }
        }
        else
        {
            // The cell the source found, or a search seeded by its hint
            if (!located)
            {
                cell[i] = locator_.find(position[i], cell[i]);
            }
            if (cell[i] >= 0 && centreOnly)
            {
                kernelCells_.append(cell[i]);
                kernelWeights_.append(1.0);
            }
            else if (cell[i] >= 0)
            {
                voidFraction_->kernel
                (
                    locator_, position[i], radius[i], cell[i], cells, weights
                );
                kernelCells_.append(cells);
                kernelWeights_.append(weights);
            }
        }

        lastTag_[i] = tag[i];
        lastPosition_[i] = position[i];
        lastRadius_[i] = radius[i];
        lastCell_[i] = cell[i];

        if (cell[i] < 0)
        {
            ++nOutside_;
            cellVolume[i] = 0;
            continue;
        }
        cellVolume[i] = V[cell[i]];

        const scalar Vs = parcels_.volume(i);
        for (label k = kernelStart_[i]; k < kernelCells_.size(); ++k)
        {
            theta[kernelCells_[k]] += kernelWeights_[k]*Vs;
        }
    }
    kernelStart_[n] = kernelCells_.size();

    theta /= V;
    theta_.correctBoundaryConditions();

    const label nOutsideAll = returnReduce(nOutside_, sumOp<label>());
    if (nOutsideAll)
    {
        WarningInFunction
            << nOutsideAll << " of " << returnReduce(n, sumOp<label>())
            << " parcels are outside the mesh and are ignored" << endl;
    }
}


void Foam::parcelCoupling::updateGasVelocity
(
    const surfaceScalarField& alphaPhic,
    const volScalarField& alphac
)
{
    // fvc::reconstruct(alphaPhic)/alphac, with reconstruct's factor of the
    // mesh alone, inv(sum_f SfHat Sf), made once (again if the mesh
    // changes)
    if (mesh_.changing() || !invSfSf_.valid())
    {
        SfHat_.reset(new surfaceVectorField(mesh_.Sf()/mesh_.magSf()));
        invSfSf_.reset
        (
            new volTensorField(inv(fvc::surfaceSum(SfHat_()*mesh_.Sf())))
        );
    }
    const tmp<volVectorField> tsum(fvc::surfaceSum(SfHat_()*alphaPhic));
    Ugas_.primitiveFieldRef() =
        (invSfSf_().primitiveField() & tsum().primitiveField())
       /alphac.primitiveField();
    Ugas_.correctBoundaryConditions();
}


void Foam::parcelCoupling::computeKsl
(
    const surfaceScalarField& alphaPhic,
    const volScalarField& alphac
)
{
    updateGasVelocity(alphaPhic, alphac);

    const scalar rho = rhoc_.value();
    const scalar mu = rho*nuc_.value();
    const scalarField& V = mesh_.V();

    scalarField& Ksl = Ksl_.primitiveFieldRef();
    vectorField& KslUp = KslUp_.primitiveFieldRef();
    Ksl = 0;
    KslUp = Zero;
    nLimited_ = 0;

    const labelUList& cell = parcels_.cell();
    const UList<vector>& velocity = parcels_.velocity();
    const scalarUList& radius = parcels_.radius();
    scalarUList& alphacP = parcels_.alphac();
    UList<vector>& UgasP = parcels_.Ugas();
    scalarUList& KslP = parcels_.Ksl();
    const scalarField& alphacI = alphac.primitiveField();
    const vectorField& UgasI = Ugas_.primitiveField();

    // The drag law's factor of alphac alone, once per cell, for the
    // parcels whose kernel is that one cell (stamped: nothing per cell is
    // reset per step)
    const bool perCell = drag_->factorsVoidage();
    if (perCell && voidageStamp_.size() != mesh_.nCells())
    {
        voidageStamp_.setSize(mesh_.nCells(), -1);
        cellVoidage_.setSize(mesh_.nCells());
    }
    ++stamp_;

    for (label i = 0; i < parcels_.size(); ++i)
    {
        if (cell[i] < 0)
        {
            alphacP[i] = 1;
            KslP[i] = 0;
            continue;
        }

        // Kernel values are convex combinations of limited cell values
        alphacP[i] = max(atParcel(i, alphacI), alphaMin_);
        UgasP[i] = atParcel(i, UgasI);
        const scalar magUr = mag(UgasP[i] - velocity[i]);

        // A kernel of one cell of weight 1 has that cell's gas fraction:
        // the law's factor of it is the cell's
        const label k0 = kernelStart_[i];
        scalar betaHat;
        if
        (
            perCell
         && kernelStart_[i + 1] == k0 + 1 && kernelWeights_[k0] == 1
        )
        {
            const label c = kernelCells_[k0];
            if (voidageStamp_[c] != stamp_)
            {
                cellVoidage_[c] = drag_->voidage(alphacP[i]);
                voidageStamp_[c] = stamp_;
            }
            betaHat = drag_->betaHat
            (
                alphacP[i], cellVoidage_[c], magUr, 2*radius[i], rho, mu
            );
        }
        else
        {
            betaHat = drag_->betaHat(alphacP[i], magUr, 2*radius[i], rho, mu);
        }
        const scalar solid = 1 - alphacP[i];
        if (betaHat*solid > maxKsl_)
        {
            betaHat = maxKsl_/solid;
            ++nLimited_;
        }
        KslP[i] = parcels_.volume(i)*betaHat;

        for (label k = kernelStart_[i]; k < kernelStart_[i + 1]; ++k)
        {
            Ksl[kernelCells_[k]] += kernelWeights_[k]*KslP[i];
            KslUp[kernelCells_[k]] += kernelWeights_[k]*KslP[i]*velocity[i];
        }
    }

    Ksl /= V;
    KslUp /= V;
    Ksl_.correctBoundaryConditions();
    KslUp_.correctBoundaryConditions();
}


Foam::tmp<Foam::volVectorField> Foam::parcelCoupling::dragOnGas() const
{
    return KslUp_ - Ksl_*Ugas_;
}


void Foam::parcelCoupling::evaluate
(
    const surfaceScalarField& alphaPhic,
    const volScalarField& alphac,
    const volScalarField& p
)
{
    updateGasVelocity(alphaPhic, alphac);

    const scalar rho = rhoc_.value();
    const volVectorField gradp(fvc::grad(p));

    vector sumDrag(Zero), sumExplicit(Zero), sumPacking(Zero);
    scalar solidVolume = 0;

    // Particle stress (packingModel); none: nothing computed
    scalar maxTheta = 0, maxTau = 0, maxStiffness = 0, maxDiffusivity = 0;
    scalar rhoMin = GREAT;
    nPackingLimited_ = 0;
    if (packing_->active())
    {
        updatePackingStress(maxTheta, maxTau, maxStiffness, maxDiffusivity);
    }

    const labelUList& cell = parcels_.cell();
    UList<vector>& UgasP = parcels_.Ugas();
    UList<vector>& Fexplicit = parcels_.Fexplicit();

    for (label i = 0; i < parcels_.size(); ++i)
    {
        if (cell[i] < 0)
        {
            UgasP[i] = Zero;
            Fexplicit[i] = Zero;
            continue;
        }
        const scalar Vs = parcels_.volume(i);
        UgasP[i] = atParcel(i, Ugas_.primitiveField());
        Fexplicit[i] = -Vs*rho*atParcel(i, gradp.primitiveField());
        if (gradTau_.valid())
        {
            // Particle-particle force: to the parcel only, not to the gas
            const vector Fpack = packingForce(i);
            Fexplicit[i] += Fpack;
            sumPacking += Fpack;
            rhoMin = min(rhoMin, parcels_.density()[i]);
        }

        sumDrag += parcels_.dragForce(i);
        sumExplicit += Fexplicit[i];
        solidVolume += Vs;
    }

    if (gradTau_.valid())
    {
        reduce(sumPacking, sumOp<vector>());
        writePacking
        (
            sumPacking, maxTheta, maxTau, maxStiffness, maxDiffusivity, rhoMin
        );
        gradTau_.clear();
        gradGradTau_.clear();
    }
    reduce(sumDrag, sumOp<vector>());
    reduce(sumExplicit, sumOp<vector>());
    reduce(solidVolume, sumOp<scalar>());
    const label nParcelsAll = returnReduce(parcels_.size(), sumOp<label>());
    const label nOutsideAll = returnReduce(nOutside_, sumOp<label>());
    const label nLimitedAll = returnReduce(nLimited_, sumOp<label>());

    // Force on the gas from the very field the gas equation uses
    const vector Fgas = gSum(dragOnGas()().primitiveField()*mesh_.V());

    if (balanceFile_.valid())
    {
        balanceFile_()
            << mesh_.time().timeName() << ' ' << nParcelsAll << ' '
            << nOutsideAll << ' ' << nLimitedAll << ' ' << solidVolume << ' '
            << Fgas.x() << ' ' << Fgas.y() << ' ' << Fgas.z() << ' '
            << sumDrag.x() << ' ' << sumDrag.y() << ' ' << sumDrag.z() << ' '
            << sumExplicit.x() << ' ' << sumExplicit.y() << ' '
            << sumExplicit.z() << endl;
    }

    Info<< "bgkParcelCoupling: force on gas " << Fgas
        << " N, sum of parcel drag " << sumDrag << " N";
    if (nLimitedAll)
    {
        Info<< ", " << nLimitedAll << " parcels at maxKsl";
    }
    Info<< endl;

    source_->send(parcels_);
}


void Foam::parcelCoupling::write() const
{
    if (mesh_.time().writeTime())
    {
        source_->write(parcels_);
    }
}
