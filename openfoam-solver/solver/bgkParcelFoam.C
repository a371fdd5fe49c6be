/*---------------------------------------------------------------------------*\
    bgk-cfdem: OpenFOAM side of the CFD-DEM coupling (OpenFOAM v1912)

Application
    bgkParcelFoam

Description
    Transient incompressible solver for a gas flowing through DEM parcels
    (PIMPLE), volume-averaged equations "model A" (Zhou et al. 2010,
    set II; CFDEM "A"):

        d(alphac)/dt + div(alphac U) = 0
        d(alphac U)/dt + div(alphac U U) - div(alphac nu grad U)
            = -alphac grad(p) + alphac g + (Ksl/rho)(Up - U)

    with U the interstitial gas velocity, p the kinematic pressure
    (static pressure / rho, includes the hydrostatic part), alphac the gas
    volume fraction built from the parcels (>= alphaMin) and Ksl the
    volumetric exchange coefficient summed from the parcels.  The drag
    source is semi-implicit (fvm::Sp(Ksl/rho, U) plus the explicit
    Ksl Up/rho, the latter added to the face fluxes as in DPMFoam).
    Parcels come from a run-time selected parcelSource; per parcel the
    coupling returns Ksl, the gas velocity, the explicit pressure-gradient
    force, the cell and its volume (see libbgkParcelCoupling).

    Laminar gas; serial or parallel (-parallel, decomposePar).

    Case files:
        0/U, 0/p                       gas velocity [m/s], kinematic p
        constant/transportProperties   nu [m^2/s], rho [kg/m^3]
        constant/g                     gravity
        constant/couplingProperties    parcelSource, voidFractionModel,
                                       dragModel, alphaMin, maxKsl
        system/fvSolution              PIMPLE dict, solvers p, pFinal,
                                       U, UFinal

    Written: U, p, phi, alpha.air (gas fraction), thetaParcels, Ksl,
    <time>/parcelCoupling (per parcel, staticParcelFile) and
    postProcessing/bgkParcelCoupling/<t0>/coupling.dat (momentum balance).

\*---------------------------------------------------------------------------*/

#include "fvCFD.H"
#include "pimpleControl.H"
#include "parcelCoupling.H"

int main(int argc, char *argv[])
{
    argList::addNote
    (
        "Transient incompressible gas flow through DEM parcels"
        " (volume-averaged model A, PIMPLE, semi-implicit drag)."
    );

    #include "setRootCaseLists.H"
    #include "createTime.H"
    #include "createMesh.H"
    #include "createControl.H"
    #include "createTimeControls.H"
    #include "createFields.H"
    #include "initContinuityErrs.H"

    Info<< "\nStarting time loop\n" << endl;

    while (runTime.run())
    {
        #include "readTimeControls.H"
        #include "CourantNo.H"
        #include "setDeltaT.H"

        ++runTime;

        Info<< "Time = " << runTime.timeName() << nl << endl;

        // Parcels of this step: location, kernels, solid fraction
        coupling.update();

        alphac = max(1.0 - coupling.theta(), alphacMin);
        alphac.correctBoundaryConditions();
        alphacf = fvc::interpolate(alphac);
        alphaPhic = alphacf*phic;

        // Exchange coefficients and the gas velocity the parcels see, from
        // the current gas state
        coupling.computeKsl(alphaPhic, alphac);

        // Drag on the gas, kinematic: Ksl (U_p - Ugas), the exact reaction
        // of the parcels' drag; made implicit through Ksl at the faces
        // (UcEqn.H)
        const volScalarField KslByRho("KslByRho", coupling.Ksl()/rhoc);
        const volVectorField dragByRho("dragByRho", coupling.dragOnGas()/rhoc);

        // --- Pressure-velocity PIMPLE corrector loop
        while (pimple.loop())
        {
            #include "UcEqn.H"

            // --- Pressure corrector loop
            while (pimple.correct())
            {
                #include "pEqn.H"
            }
        }

        // Per-parcel results with the new gas state; momentum balance
        coupling.evaluate(alphaPhic, alphac, p);

        runTime.write();
        coupling.write();

        runTime.printExecutionTime(Info);
    }

    Info<< "End\n" << endl;

    return 0;
}
