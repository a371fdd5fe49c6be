// Pressure equation of model A: the face flux of the interstitial velocity
// is phic = phiHbyA - alphacf*rAUcf*snGrad(p)*|Sf|, and continuity
// ddt(alphac) + div(alphacf*phic) = 0 gives laplacian(alphacf^2 rAUcf, p).
{
    volVectorField HbyA(constrainHbyA(rAUc*UcEqn.H(), Uc, p));

    // Face time derivative from the face fluxes: alphac (phic - phic^o)/dt.
    // Uc is reconstructed from the fluxes (below), so flux(Uc^o) differs
    // from phic^o by O(1) even at steady state (3x3 column: 74 % of the
    // lateral flux); fvc::ddtCorr's coefficient 1 - |phiCorr|/|phic| then
    // drops to ~0.45 there and leaves (1 - c)(phic^o - flux(Uc^o))/dt, a
    // damping of the face flux that grows as 1/dt.  Hence the full
    // correction (coefficient 1) on internal and coupled faces, none on the
    // other boundary faces.
    surfaceScalarField phiCorr0
    (
        phic.oldTime() - fvc::flux(Uc.oldTime())
    );
    forAll(phiCorr0.boundaryField(), patchi)
    {
        if (!phiCorr0.boundaryField()[patchi].coupled())
        {
            phiCorr0.boundaryFieldRef()[patchi] = 0;
        }
    }
    const surfaceScalarField phicDdtCorr
    (
        alphacf*rAUcf*phiCorr0/runTime.deltaT()
    );
    surfaceScalarField phiHbyA("phiHbyA", fvc::flux(HbyA) + phicDdtCorr);

    // Internal and coupled (processor, cyclic) faces: H interpolated, then
    // divided by the face diagonal, as for the drag (UcEqn.H).
    // fvc::flux(rAUc*H) would hand the face next to a drag-free cell
    // (plenum, freeboard, bubble) that cell's velocity for free and the bed's
    // pressure drop would miss part of the drag.  Other boundary faces keep
    // the constrained HbyA.
    {
        const surfaceScalarField phiHbyAFaces
        (
            rAUcf*fvc::flux(UcEqn.H()) + phicDdtCorr
        );
        phiHbyA.primitiveFieldRef() = phiHbyAFaces.primitiveField();
        forAll(phiHbyA.boundaryField(), patchi)
        {
            if (phiHbyA.boundaryField()[patchi].coupled())
            {
                phiHbyA.boundaryFieldRef()[patchi] =
                    phiHbyAFaces.boundaryField()[patchi];
            }
        }
    }

    if (p.needReference())
    {
        adjustPhi(phiHbyA, Uc, p);
    }

    phiHbyA += phicForces;

    // Update the pressure BCs to ensure flux consistency
    const surfaceScalarField Dpf("Dpf", alphacf*rAUcf);
    constrainPressure(p, Uc, phiHbyA, Dpf);

    // Non-orthogonal pressure corrector loop
    while (pimple.correctNonOrthogonal())
    {
        fvScalarMatrix pEqn
        (
            fvm::laplacian(alphacf*Dpf, p)
         ==
            fvc::ddt(alphac) + fvc::div(alphacf*phiHbyA)
        );

        pEqn.setReference(pRefCell, pRefValue);

        pEqn.solve(mesh.solver(p.select(pimple.finalInnerIter())));

        if (pimple.finalNonOrthogonalIter())
        {
            phic = phiHbyA - pEqn.flux()/alphacf;

            p.relax();

            Uc = HbyA
              + rAUc*fvc::reconstruct((phicForces - pEqn.flux()/alphacf)/rAUcf);
            Uc.correctBoundaryConditions();
        }
    }

    alphaPhic = alphacf*phic;

    // Cell velocity from the conservative fluxes (the superficial velocity
    // over the cell's gas fraction, as the parcels see it), not from the
    // cell momentum balance: in drag-dominated cells next to a jump of Ksl
    // the latter departs from the face fluxes (alphac*Uc 40 % below the
    // superficial velocity in the bottom layer of a packed bed), and that
    // error would return through H and the time derivative.
    Uc = fvc::reconstruct(alphaPhic)/alphac;
    Uc.correctBoundaryConditions();
}

#include "continuityErrs.H"
