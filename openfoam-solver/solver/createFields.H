#include "readGravitationalAcceleration.H"

Info<< "Reading transportProperties\n" << endl;
IOdictionary transportProperties
(
    IOobject
    (
        "transportProperties",
        runTime.constant(),
        mesh,
        IOobject::MUST_READ_IF_MODIFIED,
        IOobject::NO_WRITE
    )
);

const dimensionedScalar nuc("nu", dimViscosity, transportProperties);
const dimensionedScalar rhoc("rho", dimDensity, transportProperties);

Info<< "Reading field U\n" << endl;
volVectorField Uc
(
    IOobject
    (
        "U",
        runTime.timeName(),
        mesh,
        IOobject::MUST_READ,
        IOobject::AUTO_WRITE
    ),
    mesh
);

Info<< "Reading field p\n" << endl;
volScalarField p
(
    IOobject
    (
        "p",
        runTime.timeName(),
        mesh,
        IOobject::MUST_READ,
        IOobject::AUTO_WRITE
    ),
    mesh
);

Info<< "Reading/calculating face flux field phi\n" << endl;
surfaceScalarField phic
(
    IOobject
    (
        "phi",
        runTime.timeName(),
        mesh,
        IOobject::READ_IF_PRESENT,
        IOobject::AUTO_WRITE
    ),
    fvc::flux(Uc)
);

label pRefCell = 0;
scalar pRefValue = 0.0;
setRefCell(p, pimple.dict(), pRefCell, pRefValue);
mesh.setFluxRequired(p.name());

Info<< "Creating the parcel coupling\n" << endl;
parcelCoupling coupling(mesh, rhoc, nuc);

const scalar alphacMin(coupling.alphaMin());

// Gas volume fraction: from the parcels. On a restart, the gas fraction
// written at the start time instead: it is the one the uninterrupted run
// had at this time (that of the previous exchange), and it becomes the old
// time level of the first step, so that the first d(alpha)/dt is the
// uninterrupted run's and not zero
coupling.update();

volScalarField alphac
(
    IOobject
    (
        "alpha.air",
        runTime.timeName(),
        mesh,
        IOobject::NO_READ,
        IOobject::AUTO_WRITE
    ),
    max(1.0 - coupling.theta(), alphacMin),
    zeroGradientFvPatchScalarField::typeName
);
{
    IOobject alphaWritten
    (
        alphac.name(),
        runTime.timeName(),
        mesh,
        IOobject::MUST_READ,
        IOobject::NO_WRITE
    );
    if (alphaWritten.typeHeaderOk<volScalarField>(true))
    {
        Info<< "Reading " << alphac.name() << " of the start time (restart)"
            << nl << endl;
        alphac = volScalarField(alphaWritten, mesh);
    }
}
alphac.oldTime();

surfaceScalarField alphacf("alphacf", fvc::interpolate(alphac));
surfaceScalarField alphaPhic("alphaPhic", alphacf*phic);

// pEqn.H writes the face time derivative for the Euler scheme (the full ddt
// correction of the face flux); refuse any other scheme
{
    ITstream& is = mesh.ddtScheme("ddt(" + alphac.name() + ',' + Uc.name() + ')');
    const word scheme(is);
    is.rewind();
    if (scheme != "Euler")
    {
        FatalErrorInFunction
            << "ddtSchemes: bgkParcelFoam needs Euler for ddt("
            << alphac.name() << ',' << Uc.name() << "), got '" << scheme
            << "'" << exit(FatalError);
    }
}
