/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)
\*---------------------------------------------------------------------------*/

#include "parcelCoupling.H"
#include "checkedRead.H"
#include "fvcGrad.H"
#include "fvcReconstruct.H"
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
    scalar& maxStiffness
)
{
    volScalarField& tau = tauPacking_();
    const scalarField& theta = theta_.primitiveField();
    scalarField& tauI = tau.primitiveFieldRef();
    maxTheta = 0;
    maxTau = 0;
    maxStiffness = 0;
    forAll(tauI, c)
    {
        tauI[c] = packing_->tau(theta[c]);
        maxTheta = max(maxTheta, theta[c]);
        maxTau = max(maxTau, tauI[c]);
        maxStiffness = max(maxStiffness, packing_->dTauDTheta(theta[c]));
    }
    tau.correctBoundaryConditions();
    reduce(maxTheta, maxOp<scalar>());
    reduce(maxTau, maxOp<scalar>());
    reduce(maxStiffness, maxOp<scalar>());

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
    const couplingParcel& pc = parcels_[i];

    // Stress gradient at the parcel: kernel interpolation of the cell
    // gradient (as grad p) plus its linear variation inside the parcel's
    // cell
    vector g = atParcel(i, gradTau_().primitiveField());
    if (packingCompact_)
    {
        g += (pc.position - mesh_.C()[pc.cell]) & gradGradTau_()[pc.cell];
    }

    // theta at the parcel includes the parcel's own volume, so it is > 0;
    // the floor only guards against round-off in a dilute kernel
    const scalar thetaP =
        max(atParcel(i, theta_.primitiveField()), scalar(1e-6));
    vector F = -pc.volume()*g/thetaP;

    // Acceleration cap (lone parcels next to a dense cell)
    const scalar Fmax = packing_->maxAcceleration()*pc.volume()*pc.density;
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
    scalar rhoMin
)
{
    // Compression waves of the parcel phase, c = sqrt(dtau/dtheta/rho_p),
    // must be resolved by the coupling window: T < dx/c
    reduce(rhoMin, minOp<scalar>());
    const label nCapped = returnReduce(nPackingLimited_, sumOp<label>());
    const scalar dx = Foam::cbrt(gMin(mesh_.V()));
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
            << ' ' << nCapped << endl;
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
    nPackingLimited_(0)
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

    // last* are compared and updated in the same pass: index i is read
    // before it is overwritten, entries from nLast on are new
    const label nLast = lastTag_.size();
    lastTag_.setSize(n);
    lastPosition_.setSize(n);
    lastRadius_.setSize(n);
    lastCell_.setSize(n);

    forAll(parcels_, i)
    {
        couplingParcel& p = parcels_[i];
        kernelStart_[i] = kernelCells_.size();

        if
        (
            i < nLast
         && lastTag_[i] == p.tag
         && lastPosition_[i] == p.position
         && lastRadius_[i] == p.radius
        )
        {
            // Unchanged parcel: its location and kernel stay
            p.cell = lastCell_[i];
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
                p.cell = locator_.find(p.position, p.cell);
            }
            if (p.cell >= 0)
            {
                voidFraction_->kernel(locator_, p, p.cell, cells, weights);
                kernelCells_.append(cells);
                kernelWeights_.append(weights);
            }
        }

        lastTag_[i] = p.tag;
        lastPosition_[i] = p.position;
        lastRadius_[i] = p.radius;
        lastCell_[i] = p.cell;

        if (p.cell < 0)
        {
            ++nOutside_;
            p.cellVolume = 0;
            continue;
        }
        p.cellVolume = V[p.cell];

        const scalar Vs = p.volume();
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
    Ugas_.primitiveFieldRef() =
        fvc::reconstruct(alphaPhic)().primitiveField()/alphac.primitiveField();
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

    forAll(parcels_, i)
    {
        couplingParcel& p = parcels_[i];
        if (p.cell < 0)
        {
            p.Ksl = 0;
            continue;
        }

        // Kernel values are convex combinations of limited cell values
        p.alphac = max(atParcel(i, alphac.primitiveField()), alphaMin_);
        p.Ugas = atParcel(i, Ugas_.primitiveField());

        scalar betaHat = drag_->betaHat
        (
            p.alphac, mag(p.Ugas - p.velocity), 2*p.radius, rho, mu
        );
        const scalar solid = 1 - p.alphac;
        if (betaHat*solid > maxKsl_)
        {
            betaHat = maxKsl_/solid;
            ++nLimited_;
        }
        p.Ksl = p.volume()*betaHat;

        for (label k = kernelStart_[i]; k < kernelStart_[i + 1]; ++k)
        {
            Ksl[kernelCells_[k]] += kernelWeights_[k]*p.Ksl;
            KslUp[kernelCells_[k]] += kernelWeights_[k]*p.Ksl*p.velocity;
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
    scalar maxTheta = 0, maxTau = 0, maxStiffness = 0, rhoMin = GREAT;
    nPackingLimited_ = 0;
    if (packing_->active())
    {
        updatePackingStress(maxTheta, maxTau, maxStiffness);
    }

    forAll(parcels_, i)
    {
        couplingParcel& pc = parcels_[i];
        if (pc.cell < 0)
        {
            pc.Ugas = Zero;
            pc.Fexplicit = Zero;
            continue;
        }
        pc.Ugas = atParcel(i, Ugas_.primitiveField());
        pc.Fexplicit = -pc.volume()*rho*atParcel(i, gradp.primitiveField());
        if (gradTau_.valid())
        {
            // Particle-particle force: to the parcel only, not to the gas
            const vector Fpack = packingForce(i);
            pc.Fexplicit += Fpack;
            sumPacking += Fpack;
            rhoMin = min(rhoMin, pc.density);
        }

        sumDrag += pc.dragForce();
        sumExplicit += pc.Fexplicit;
        solidVolume += pc.volume();
    }

    if (gradTau_.valid())
    {
        reduce(sumPacking, sumOp<vector>());
        writePacking(sumPacking, maxTheta, maxTau, maxStiffness, rhoMin);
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
