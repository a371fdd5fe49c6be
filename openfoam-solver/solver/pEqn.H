// Pressure equation of model A: the face flux of the interstitial velocity
// is phic = phiHbyA - alphacf*rAUcf*snGrad(p)*|Sf|, and continuity
// ddt(alphac) + div(alphacf*phic) = 0 gives laplacian(alphacf^2 rAUcf, p).
{
    volVectorField HbyA(constrainHbyA(rAUc*UcEqn.H(), Uc, p));

    const surfaceScalarField phicDdtCorr
    (
        alphacf*rAUcf*fvc::ddtCorr(Uc, phic)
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
